"""One validation case of the full profile at its finest resolution, without the rest of the full
campaign: its runs, validation rows and report through the same code as ``mpsval vv``
(mpsval.vv.campaign.run), with the quick profile's operator verification beside them.

``mpsval vv --profile full`` runs every case at every resolution (hours). A case's acceptance is
read at the full profile's finest dx; this runs that dx alone, for the presets the full profile
gives the case, so its rows are the full profile's for that resolution. With ``--all-resolutions``
it runs every resolution the full profile gives the case, so the rows include its Grid
Convergence Index; with ``--presets``, some of the case's presets only.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/full_finest.py dam-break-kleefsman [--workers 2]
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/full_finest.py hydrostatic-3d --all-resolutions
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/full_finest.py dam-break-kleefsman --presets cmps-hs-hl-wc-asym-vp-shift

Each finished run is kept in the output directory (default ``reports/vv-CASE-finest``) and reused
when the command is run again; a run is archived when it ends, so one interrupted part-way starts
again from the beginning.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

from mpsval.vv import campaign
from mpsval.vv.reference_data import data_dir

ROOT = Path(__file__).resolve().parent.parent


def run_finest(case: str, out: Path, data: Path | None, workers: int, all_resolutions: bool = False,
               presets: tuple[str, ...] = ()) -> float:
    """The campaign of ``case`` at the full profile's finest dx (or at all its resolutions) in
    ``out``, for ``presets`` of those the full profile gives it (all when empty); the finest dx."""
    if case not in campaign.FULL_VALIDATION:
        raise SystemExit(f"case {case!r} is not in the full profile; choose one of {', '.join(campaign.FULL_VALIDATION)}")
    full = campaign.FULL_VALIDATION[case]
    runs = full if all_resolutions else dataclasses.replace(full, resolutions=(min(full.resolutions),))
    given = runs.presets or tuple(campaign.PRESETS)
    if unknown := [p for p in presets if p not in given]:
        raise SystemExit(f"--presets {' '.join(unknown)}: the full profile runs {case} for {', '.join(given)} only")
    if presets:
        runs = dataclasses.replace(runs, presets=tuple(presets))
    name = f"full-{case}" if all_resolutions else f"full-{case}-finest"
    profile = dataclasses.replace(campaign.PROFILES["quick"], name=name, validation={case: runs}, gates_of="full")
    campaign.run(profile, out, data_dir=data or data_dir(), workers=campaign.Workers(processes=workers, threads=1))
    return min(full.resolutions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("case", help="a case of the full profile (mpsval/vv/campaign.py FULL_VALIDATION)")
    parser.add_argument("--out", type=Path, help="output directory (default: reports/vv-CASE-finest)")
    parser.add_argument("--data-dir", type=Path, help="experimental data (default: $MPSVAL_DATA or ../shared/data)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes, one thread each (default 1)")
    parser.add_argument("--all-resolutions", action="store_true",
                        help="every resolution the full profile gives the case, for its Grid Convergence Index")
    parser.add_argument("--presets", nargs="+", default=(),
                        help="some of the presets the full profile gives the case (default: all of them)")
    args = parser.parse_args()
    default_out = ROOT / "reports" / (f"vv-{args.case}-full" if args.all_resolutions else f"vv-{args.case}-finest")
    run_finest(args.case, args.out or default_out, args.data_dir, args.workers, args.all_resolutions,
               tuple(args.presets))


if __name__ == "__main__":
    main()
