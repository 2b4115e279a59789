"""netCDF archives of mpsval (DESIGN §4): provenance and the V&V archive.

The V&V archive is one netCDF4 file whose groups are xarray Datasets: ``/convergence`` and
``/conservation`` now, ``/validation/<case>`` and ``/experiment/<case>`` later. Writers hand over
a mapping of group paths to Datasets, so a new group needs no change here. Root attributes carry
the provenance (CF-1.11 and ACDD-1.3 global attributes) and the campaign profile.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

import mpsval
from mpsval import kernels

REPOSITORY = Path(__file__).resolve().parent.parent
CONVENTIONS = "CF-1.11, ACDD-1.3"
REFERENCES = ("Gotoh, H. and Khayyer, A. (2008): Improved MPS methods for refined simulation of free-surface "
              "hydrodynamic flows. Proc. ICHE 2008, Nagoya. https://hdl.handle.net/20.500.11970/110164")
ENGINE = "netcdf4"


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", *args], cwd=REPOSITORY, capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_commit() -> str:
    """HEAD of the source tree, with "+dirty" when it has uncommitted changes, or "unknown"."""
    commit = _git("rev-parse", "HEAD")
    if commit is None:
        return "unknown"
    return commit + ("+dirty" if _git("status", "--porcelain", "--untracked-files=no") else "")


def provenance() -> dict[str, Any]:
    """What produced a result: versions, commit, threads, command line, time (UTC)."""
    max_threads, used_threads = kernels.threads()
    return {
        "mpsval_version": mpsval.__version__,
        "git_commit": git_commit(),
        "omp_max_threads": max_threads,
        "omp_threads_used": used_threads,
        "argv": " ".join(sys.argv),
        "python_version": platform.python_version(),
        "numpy_version": np.__version__,
        "xarray_version": xr.__version__,
        "date_created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
    }


def global_attributes(title: str, summary: str, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """CF/ACDD global attributes with the provenance; ``extra`` values that are not numbers or
    strings are stored as JSON (netCDF attributes hold no mappings or booleans)."""
    prov = provenance()
    attrs = {
        "Conventions": CONVENTIONS,
        "title": title,
        "summary": summary,
        "source": f"mpsval {prov['mpsval_version']} (git {prov['git_commit']})",
        "history": f"{prov['date_created']}: {prov['argv']}",
        "references": REFERENCES,
        **prov,
    }
    for key, value in (extra or {}).items():
        is_plain = isinstance(value, (str, int, float)) and not isinstance(value, bool)
        attrs[key] = value if is_plain else json.dumps(value, sort_keys=True)
    return attrs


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
        "consistency ratios and momentum conservation",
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
