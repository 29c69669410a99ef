"""rover-fw: firmware of an omnidirectional rover navigating by VL-Explore."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rover-fw")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
