"""Config errors. Each names the file, the key, the offending value and the allowed range."""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "ConfigFileError",
    "ConfigRangeError",
    "ConfigTypeError",
    "UnknownKeyError",
]


class ConfigError(Exception):
    """Base of all configuration errors; ``problems`` lists every problem found in one load."""

    def __init__(self, message: str, problems: tuple[ConfigError, ...] = ()) -> None:
        super().__init__(message)
        self.problems: tuple[ConfigError, ...] = problems or (self,)


class ConfigFileError(ConfigError):
    """The file is missing, unreadable, or not valid TOML."""


class UnknownKeyError(ConfigError):
    """A section or key the schema does not declare (usually a typo)."""


class ConfigTypeError(ConfigError):
    """A value of the wrong type (a string where a number belongs, a float for an int, ...)."""


class ConfigRangeError(ConfigError):
    """A value outside its declared min/max, choices or length."""
