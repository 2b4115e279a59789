"""Provenance of every result: versions, git commit, threads, command line, time, and the
CF-1.11 / ACDD-1.3 global attributes built from them."""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib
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

from mpsval.kernels import compiled as kernels
from mpsval.version import __version__

REPOSITORY = Path(__file__).resolve().parents[2]
CONVENTIONS = "CF-1.11, ACDD-1.3"
REFERENCES = ("Gotoh, H. and Khayyer, A. (2008): Improved MPS methods for refined simulation of free-surface "
              "hydrodynamic flows. Proc. ICHE 2008, Nagoya. https://hdl.handle.net/20.500.11970/110164")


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
    """What produced a result: versions, commit, threads, machine, command line, time (UTC)."""
    max_threads, used_threads = kernels.threads()
    return {
        "mpsval_version": __version__,
        "git_commit": git_commit(),
        "omp_max_threads": max_threads,
        "omp_threads_used": used_threads,
        "machine": f"{platform.node()}: {platform.system()} {platform.release()} {platform.machine()}, "
                   f"{os.cpu_count()} logical CPUs",
        "argv": " ".join(sys.argv),
        "python_version": platform.python_version(),
        "numpy_version": np.__version__,
        "xarray_version": xr.__version__,
        "date_created": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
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


#: the code that decides what a simulation computes: the method, the kernels and the case builder
#: (the case definitions themselves enter a run's key through the resolved case file)
_SOLVER_PACKAGES = ("method", "kernels", "cases")


def solver_sources() -> list[tuple[str, Path]]:
    """The files of the solver, each with the name it is hashed under: the Python modules of
    mpsval.method, mpsval.kernels and mpsval.cases with their subpackages (named by their path in the
    package, so that a module moved between them counts as a change), then the Fortran sources
    (fortran/*.f90 of the source tree, or the compiled extension when the sources are not installed)."""
    package = Path(__file__).resolve().parents[1]
    modules = sorted(f for name in _SOLVER_PACKAGES for f in (package / name).rglob("*.py"))
    fortran = sorted((REPOSITORY / "fortran").glob("*.f90"))
    named = [(f.relative_to(package.parent).as_posix(), f) for f in modules]
    return named + [(f.name, f) for f in fortran or [Path(importlib.import_module("mpsval._kernels").__file__)]]


def solver_fingerprint() -> str:
    """SHA-256 over the solver's source (:func:`solver_sources`). The V&V campaign reuses a run only
    when this, the version, the case and the options are unchanged; edits to the V&V layer, the
    report or the docs keep finished runs valid."""
    digest = hashlib.sha256()
    for name, path in solver_sources():
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()
