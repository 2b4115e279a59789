"""mpsval: a verification-and-validation grade MPS solver (Gotoh & Khayyer 2008)."""

import os

# HDF5 reads this once, when the library loads: a run writing its archive must not take HDF5's
# lock, which would make every reader of the live run fail (mpsval.io.run_archive); readers gain
# nothing from it either. Set before anything imports netCDF4; an explicit setting is kept.
os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

from mpsval.version import __version__

__all__ = ["__version__", "simulate"]


def simulate(*args, **kwargs):
    """Runs a case in memory; see :func:`mpsval.method.simulate.simulate`."""
    from mpsval.method.simulate import simulate as run

    return run(*args, **kwargs)
