"""Input and output: the run archive (CF netCDF), the V&V archive, provenance, ParaView export,
plots and run summaries."""


def __getattr__(name):
    # mpsval.io.open_run without importing netCDF4 for every user of mpsval.io
    if name == "open_run":
        from mpsval.io.run_archive import open_run

        return open_run
    raise AttributeError(f"module 'mpsval.io' has no attribute {name!r}")
