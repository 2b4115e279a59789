"""Input and output: the run archive (CF netCDF), the V&V archive, provenance, ParaView export,
plots and run summaries."""
