"""mpsval: a verification-and-validation grade MPS solver (Gotoh & Khayyer 2008)."""

from mpsval.version import __version__

__all__ = ["__version__", "simulate"]


def simulate(*args, **kwargs):
    """Runs a case in memory; see :func:`mpsval.method.simulate.simulate`."""
    from mpsval.method.simulate import simulate as run

    return run(*args, **kwargs)
