"""The one configuration schema of zerotilt, and the one place it is loaded."""

from companion.config.errors import (
    ConfigError,
    ConfigFileError,
    ConfigRangeError,
    ConfigTypeError,
    UnknownKeyError,
)
from companion.config.loader import (
    config_from_mapping,
    config_to_mapping,
    dump_toml,
    load_config,
    loads_config,
)
from companion.config.model import Config

__all__ = [
    "Config",
    "ConfigError",
    "ConfigFileError",
    "ConfigRangeError",
    "ConfigTypeError",
    "UnknownKeyError",
    "config_from_mapping",
    "config_to_mapping",
    "dump_toml",
    "load_config",
    "loads_config",
]
