"""The archive of one campaign run (a task of `mpsval vv`): one netCDF file per case x preset x
resolution, under ``VV_DIR/runs/<case>/<preset>/dx<mm>mm.nc``.

It keeps what the validation metrics and the report need, so that both are computed from files
and a finished run is never repeated:

- ``time`` (every step, s), ``gauge`` (names); ``pressure(time, gauge)`` and
  ``pressure_nearest_wall(time, gauge)`` in Pa, ``gauge_x``, ``gauge_z`` and ``nearest_wall_z``
  (the wall particle nearest each gauge) in m;
- the wall profile's measures of every step (``wall_pressure(time, wall_level)``, ``wall_depth``,
  ``wall_force``, ... as in a run archive's probes.nc, mpsval.method.series), where the case declares
  a ``[wall_profile]``;
- ``sample(sample, component)``: the case's own per-step measurements (water levels, front
  position, field errors; their layout is the case's, mpsval.vv.validation);
- snapshots at the case's output interval: ``snapshot_time``; ``snapshot_x``, ``snapshot_z``,
  ``snapshot_u``, ``snapshot_w``, ``snapshot_p`` over (snapshot, particle) as float32 and
  ``snapshot_active`` (1: a fluid particle still in the flow, or a solid one); ``kind(particle)``;
- attributes: ``case``, ``preset``, ``dx``, ``t_end``, ``rho``, ``status`` ("complete" or
  "failed: <one line>"), ``wall_seconds``, ``steps``, ``mpsval_task_key`` (what decides reuse,
  see mpsval.vv.tasks) and the provenance of every mpsval file.

A file is written to ``<name>.part`` and renamed into place, so a killed campaign leaves either a
whole archive or none.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import netCDF4
import xarray as xr

from mpsval.io.provenance import global_attributes

ENGINE = "netcdf4"
KEY = "mpsval_task_key"
COMPLETE = "complete"
#: float32 for the snapshots, as in a run archive's particles.nc, zlib level 1 with shuffle
_SNAPSHOT_ENCODING = {"dtype": "float32", "zlib": True, "complevel": 1, "shuffle": True}


def write_task_archive(path: str | os.PathLike, dataset: xr.Dataset, attributes: Mapping[str, Any]) -> Path:
    """Writes one run's archive atomically; ``attributes`` (case, preset, status, key, ...) join the
    CF/ACDD provenance attributes."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds = dataset.copy()
    ds.attrs = global_attributes("mpsval campaign run", "one run of the V&V campaign: gauge pressures at every "
                                 "step, the case's measurements and snapshots", attributes)
    encoding = {name: dict(_SNAPSHOT_ENCODING) for name in ds.data_vars if name.startswith("snapshot_")
                and name != "snapshot_active"}
    partial = path.with_name(path.name + ".part")
    ds.to_netcdf(partial, engine=ENGINE, encoding=encoding)
    os.replace(partial, path)
    return path


def read_task_archive(path: str | os.PathLike) -> xr.Dataset:
    """The whole archive in memory (the file is closed on return)."""
    with xr.open_dataset(path, engine=ENGINE) as ds:
        return ds.load()


def task_attributes(path: str | os.PathLike) -> dict[str, Any] | None:
    """The global attributes of an archive, without reading its data; None when there is no
    readable archive at ``path``."""
    try:
        with netCDF4.Dataset(path) as nc:
            return {name: nc.getncattr(name) for name in nc.ncattrs()}
    except (OSError, RuntimeError):
        return None
