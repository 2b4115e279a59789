"""The installed version of mpsval (its one source is meson.build)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mpsval")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "unknown"
