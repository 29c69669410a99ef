"""The rover configuration: schema, defaults and loading."""

from rover_fw.config.loader import ConfigError, load_config, load_config_text
from rover_fw.config.schema import RoverConfig

__all__ = ["ConfigError", "RoverConfig", "load_config", "load_config_text"]
