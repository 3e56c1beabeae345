"""The installed version of detwave (falls back to the source tree's)."""
from importlib import metadata

try:
    __version__ = metadata.version("detwave")
except metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.1.0+source"
