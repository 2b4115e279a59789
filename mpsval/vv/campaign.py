"""The V&V campaign of `mpsval vv`: profiles, the run, and the files it leaves behind.

One run computes the consistency ratios, the convergence study and the momentum invariants,
writes them as the groups of one V&V archive (``vv.nc``) and builds the summary and plots from
that archive alone (:mod:`mpsval.vv.summary`), so `mpsval report` can rebuild them later.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import xarray as xr

from mpsval.io import vv_archive as archive
from mpsval.vv import convergence as cv
from mpsval.vv import report
from mpsval.vv.conservation import conservation

ARCHIVE_NAME = "vv.nc"


@dataclass(frozen=True)
class Profile:
    """Sizes of one campaign: particles per side of the verification box for each level and
    dimension, and random-cloud sizes of the conservation check."""

    name: str
    per_side: dict[int, tuple[int, ...]]
    cloud_particles: dict[int, int]
    re_over_l0: tuple[float, ...] = cv.RE_OVER_L0


#: per_side values are 2^a 3^b (b <= 1), so that the lattice spacing 3/N is a binary fraction
#: (mpsval.vv.distributions); quick takes about a minute on 2 cores, full a few
PROFILES = {
    "quick": Profile("quick", {2: (24, 48, 96, 192), 3: (16, 24, 32, 48)}, {2: 4000, 3: 8000}),
    "full": Profile("full", {2: (24, 48, 96, 192, 384), 3: (16, 24, 32, 48, 64)}, {2: 40000, 3: 60000}),
}


def run(profile: Profile, out: Path, log: Callable[[str], None] = print) -> Path:
    """Runs the campaign, writes ``out/vv.nc``, then the summary and plots; returns the archive."""
    start = time.perf_counter()
    log(f"mpsval vv --profile {profile.name}: consistency ratios")
    ratios = cv.consistency(sorted(profile.per_side), profile.re_over_l0)
    log("convergence study")
    errors = cv.convergence(cv.Levels(profile.per_side), profile.re_over_l0,
                            log=lambda line: log(f"  {time.perf_counter() - start:6.1f} s  {line}"))
    log("momentum invariants")
    groups = {"convergence": cv.assess(xr.merge([errors, ratios])), "conservation": conservation(profile.cloud_particles)}
    options = {key: {str(k): v for k, v in value.items()} if isinstance(value, dict) else value
               for key, value in asdict(profile).items()}
    path = archive.write_vv_archive(Path(out) / ARCHIVE_NAME, groups, profile.name, options)
    report.write_report(path, Path(out))
    log(f"wrote {path} and {Path(out) / report.SUMMARY_NAME} in {time.perf_counter() - start:.0f} s")
    return path
