"""The V&V archive of mpsval (layout: docs/design.md).

The V&V archive is one netCDF4 file whose groups are xarray Datasets: ``/convergence`` and
``/conservation``, ``/validation/<case>`` and ``/experiment/<case>`` (mpsval.vv.validation). Writers hand over
a mapping of group paths to Datasets, so a new group needs no change here. Root attributes carry
the provenance (CF-1.11 and ACDD-1.3 global attributes) and the campaign profile.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import xarray as xr

from mpsval.io.provenance import global_attributes

ENGINE = "netcdf4"


def write_vv_archive(path: str | os.PathLike, groups: Mapping[str, xr.Dataset], profile: str,
                     options: Mapping[str, Any]) -> Path:
    """Writes the V&V archive: one group per entry of ``groups`` ("convergence",
    "validation/dam_break", ...), root attributes from :func:`global_attributes` with the
    ``profile`` and the campaign ``options``. Written to a temporary file and renamed into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    root = xr.Dataset(attrs=global_attributes(
        "mpsval V&V archive",
        "Verification of the discrete MPS operators of Gotoh & Khayyer (2008): convergence, lattice "
        "consistency ratios and momentum conservation; validation of the built-in cases against experiment",
        {"profile": profile, "campaign_options": dict(options)}))
    tree = xr.DataTree.from_dict({"/": root, **{f"/{name.strip('/')}": ds for name, ds in groups.items()}})
    partial = path.with_name(path.name + ".part")
    tree.to_netcdf(partial, engine=ENGINE)
    os.replace(partial, path)
    return path


def read_vv_archive(path: str | os.PathLike) -> xr.DataTree:
    """The whole V&V archive, loaded into memory."""
    # Read from the file's bytes: netCDF/HDF5 share one handle per file within a process, so
    # closing a tree opened from the path would invalidate (and crash) any other open Dataset
    # of the same file, e.g. one a caller opened with xr.open_dataset(path, group=...).
    with xr.open_datatree(Path(path).read_bytes(), engine=ENGINE) as tree:
        return tree.load().copy()
