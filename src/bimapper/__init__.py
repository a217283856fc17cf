"""bimapper: Bi-Mapper BEV semantic road mapping from surround-view cameras."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("bimapper")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
