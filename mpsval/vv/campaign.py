"""The V&V campaign of `mpsval vv`: profiles, the run, and the files it leaves behind.

One run computes the consistency ratios, the convergence study and the momentum invariants, runs
the validation cases (:mod:`mpsval.vv.validation`) for every preset at the profile's
resolutions, writes them as the groups of one V&V archive (``vv.nc``) and builds the summary and
plots from that archive alone (:mod:`mpsval.vv.report`), so `mpsval report` can rebuild them later.
:func:`strict_failures` lists, from the archive, the gated checks that fail for an operator or a
case that a preset uses (``mpsval vv --strict``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from mpsval.io import vv_archive as archive
from mpsval.method.options import PRESETS, MethodOptions
from mpsval.vv import convergence as cv
from mpsval.vv import report
from mpsval.vv import validation as val
from mpsval.vv.conservation import conservation
from mpsval.vv.validation import CaseRuns

ARCHIVE_NAME = "vv.nc"


@dataclass(frozen=True)
class Profile:
    """Sizes of one campaign: particles per side of the verification box for each level and
    dimension, and random-cloud sizes of the conservation check."""

    name: str
    per_side: dict[int, tuple[int, ...]]
    cloud_particles: dict[int, int]
    re_over_l0: tuple[float, ...] = cv.RE_OVER_L0
    #: validation cases: resolutions (dx, m) and end time of each
    validation: dict[str, CaseRuns] | None = None
    presets: tuple[str, ...] = tuple(PRESETS)


#: surge-front column width L (mpsval/cases/surge-front)
_L = 0.146
#: quick: every case coarse (the whole campaign about 6 minutes on 2 cores, see the issue 13 note);
#: full: the paper's resolution (Hu & Kashiwagi dx = 4 mm) and one coarser, the other cases at two
#: resolutions each (hours on 2 cores)
QUICK_VALIDATION = {
    "dam-break-hu-kashiwagi": CaseRuns((0.01,), 0.9),
    "dam-break-lobovsky": CaseRuns((0.02,), 1.2),
    "surge-front": CaseRuns((_L / 10,), 0.4),
    "hydrostatic": CaseRuns((0.01,), 1.0),
    "flip-through-hattori": CaseRuns((0.01,), 2.4),
}
FULL_VALIDATION = {
    "dam-break-hu-kashiwagi": CaseRuns((0.004, 0.008), 0.9),
    "dam-break-lobovsky": CaseRuns((0.005, 0.01), 1.2),
    "surge-front": CaseRuns((_L / 20, _L / 40), 0.4),
    "hydrostatic": CaseRuns((0.01, 0.005), 2.0),
    "flip-through-hattori": CaseRuns((0.005, 0.01), 2.4),
}

#: per_side values are 2^a 3^b (b <= 1), so that the lattice spacing 3/N is a binary fraction
#: (mpsval.vv.distributions); the verification of quick takes about a minute on 2 cores, full a few
PROFILES = {
    "quick": Profile("quick", {2: (24, 48, 96, 192), 3: (16, 24, 32, 48)}, {2: 4000, 3: 8000},
                     validation=QUICK_VALIDATION),
    "full": Profile("full", {2: (24, 48, 96, 192, 384), 3: (16, 24, 32, 48, 64)}, {2: 40000, 3: 60000},
                    validation=FULL_VALIDATION),
}


def presets_using(option: str) -> list[str]:
    """The presets that use an operator, from its ``option`` text ("concern = value[, value]
    (remark)"; "(number density: every method)")."""
    if option.startswith("(") and "every method" in option:
        return list(PRESETS)
    concern, _, values = option.partition("=")
    allowed = {v.strip() for v in values.split("(")[0].split(",")}
    return [name for name, fixed in PRESETS.items() if getattr(MethodOptions(**fixed), concern.strip()) in allowed]


def strict_failures(tree: xr.DataTree) -> list[str]:
    """From the archive alone: the gated order checks that miss for an operator some preset uses,
    and the gated validation rows that are not met (missed or no reference series)."""
    lines = []
    conv = tree["convergence"].to_dataset()
    if "used_by_presets" in conv:
        for index in zip(*np.nonzero(conv.order_check.values == cv.MISS), strict=True):
            case = conv.order_check[index]
            op = case.operator.item()
            users = str(conv.used_by_presets.sel(operator=op).item())
            if users:
                lines.append(f"convergence: {op} ({users}), {int(case.space_dim.item())}-D, "
                             f"{case.distribution.item()}, re/l0 = {case.re_over_l0.item():g}: order check missed")
    if "validation" in tree:
        lines += val.strict_failures({name: node.to_dataset() for name, node in tree["validation"].children.items()})
    return lines


def run(profile: Profile, out: Path, log: Callable[[str], None] = print, data_dir: Path | None = None) -> Path:
    """Runs the campaign, writes ``out/vv.nc``, then the summary and plots; returns the archive.
    ``data_dir`` holds the experimental series (None: the validation records "no reference series"
    where it needs them)."""
    start = time.perf_counter()
    log(f"mpsval vv --profile {profile.name}: consistency ratios")
    ratios = cv.consistency(sorted(profile.per_side), profile.re_over_l0)
    log("convergence study")
    errors = cv.convergence(cv.Levels(profile.per_side), profile.re_over_l0,
                            log=lambda line: log(f"  {time.perf_counter() - start:6.1f} s  {line}"))
    log("momentum invariants")
    conv = cv.assess(xr.merge([errors, ratios]))
    conv["used_by_presets"] = ("operator", [", ".join(p for p in presets_using(str(conv.option.sel(operator=op).item()))
                                                      if p in profile.presets) for op in conv.operator.values],
                               {"long_name": "presets of the campaign that use the operator (mpsval vv --strict)"})
    groups = {"convergence": conv, "conservation": conservation(profile.cloud_particles)}
    if profile.validation:
        log(f"validation against experiment: {', '.join(profile.validation)} ({', '.join(profile.presets)}); "
            f"reference data {data_dir}")
        groups.update(val.run_all(profile.validation, profile.presets, profile.name, data_dir,
                                  log=lambda line: log(f"  {time.perf_counter() - start:6.1f} s {line}")))
    options = {key: _plain(value) for key, value in asdict(profile).items()}
    options["data_dir"] = str(data_dir)
    path = archive.write_vv_archive(Path(out) / ARCHIVE_NAME, groups, profile.name, options)
    report.write_report(path, Path(out))
    log(f"wrote {path} and {Path(out) / report.SUMMARY_NAME} in {time.perf_counter() - start:.0f} s")
    return path


def _plain(value):
    """A profile field as netCDF attribute material (nested mappings and dataclasses as text keys)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if value is None:
        return "none"
    return value
