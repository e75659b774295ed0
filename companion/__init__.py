"""zerotilt companion: lands a multirotor on a rolling boat deck, from vision alone."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("zerotilt")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
