"""When the front of the SPHERIC Test 2 column (mpsval/cases/dam-break-kleefsman) reaches the level
gauges H3 and H2, which it does before it meets the box: a diagnostic of the case's impact instant,
never a test.

The x-z section of the case without the box (the tank, the column and the gauges' x; the box lies
beyond H2) runs in 2-D at several dx, and the 3-D case itself at one, each from rest until the front
has passed H2. A gauge is wet at the first step at which its level, by the validation's rule
(mpsval.method.probes.water_levels), exceeds the validation's wet level; the experiment's wet instants
are those of the same rule on the SPHERIC level series (mpsval.vv.validation.kleefsman). So the
resolution and the third dimension are separated from what the release of the column adds to the
arrival at the box.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/front_arrival.py [--dx 0.0275 0.01375 0.006875] [--dx-3d 0.05]

writes reports/front/front_arrival.csv (one row per run: dim, dx, particles, each gauge's wet instant
and its difference from the experiment's).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

import numpy as np
import pandas as pd

from mpsval.cases import Case, LevelGauge
from mpsval.cases.builtin import builtin_case
from mpsval.cases.geometry import Rectangle, Tank
from mpsval.method.options import method_options
from mpsval.method.probes import water_levels
from mpsval.method.step import Simulation
from mpsval.vv import reference_data as ref
from mpsval.vv.validation.events import first_crossing

ROOT = Path(__file__).resolve().parent.parent
CASE = "dam-break-kleefsman"
#: the gauges the front passes before the box, in the order it reaches them
GAUGES = ("H3", "H2")


def section(case: Case) -> Case:
    """The x-z section of the 3-D case through its gauges, without its walls (the box): the tank, the
    column and the level gauges at their x."""
    (column,) = case.fluid
    return dataclasses.replace(
        case, fluid=(Rectangle(column.x0, column.z0, column.x1, column.z1),), walls=(), wall_motion=(),
        tank=Tank(case.tank.width, case.tank.height), gravity=None, velocity_gradient=None, velocity_offset=None,
        gauges=(), level_gauges=tuple(LevelGauge(g.name, g.position[:1]) for g in case.level_gauges),
        domain=(case.domain[0], case.domain[2], case.domain[3], case.domain[5]), wall_profile=None)


def wet_instants(case: Case, preset: str, dx: float) -> tuple[int, dict[str, float]]:
    """The particle count and the wet instant of each of GAUGES, stepping until every one is wet."""
    sim = Simulation(case, method_options(preset), dx)
    gauges = [g for g in case.level_gauges if g.name in GAUGES]
    lines = np.array([g.position for g in gauges])
    times, levels = [0.0], [np.zeros(len(gauges))]
    while levels[-1].min() <= ref.KLEEFSMAN_WET_LEVEL and sim.time < case.t_end:
        sim.step()
        times.append(sim.time)
        levels.append(water_levels(lines, sim.particles.pos[: sim.n_fluid][~sim.inactive[: sim.n_fluid]], dx))
    series = np.array(levels)
    return sim.particles.n, {g.name: first_crossing(np.array(times), series[:, k], ref.KLEEFSMAN_WET_LEVEL)
                             for k, g in enumerate(gauges)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dx", type=float, nargs="*", default=[0.0275, 0.01375, 0.006875],
                        help="particle spacings of the 2-D section (m; default H/20, H/40, H/80)")
    parser.add_argument("--dx-3d", type=float, nargs="*", default=[0.05],
                        help="particle spacings of the 3-D case (m; default 0.05, H/11: about 10 CPU minutes)")
    parser.add_argument("--preset", default="cmps-hs")
    parser.add_argument("--data-dir", type=Path, help="experimental data (default: $MPSVAL_DATA or ../shared/data)")
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "front")
    args = parser.parse_args()
    levels = ref.kleefsman_water_levels(args.data_dir or ref.data_dir())
    experiment = {g: first_crossing(levels[g].x, levels[g].y, ref.KLEEFSMAN_WET_LEVEL) for g in GAUGES}
    print("experiment: " + ", ".join(f"{g} wet at {experiment[g]:.3f} s" for g in GAUGES))
    case = builtin_case(CASE)
    rows = []
    for dim, spacings in ((2, args.dx), (3, args.dx_3d)):
        for dx in spacings:
            particles, wet = wet_instants(section(case) if dim == 2 else case, args.preset, dx)
            row = {"dim": dim, "dx": dx, "particles": particles, "preset": args.preset}
            for g in GAUGES:
                row[f"{g}_wet"], row[f"{g}_minus_experiment"] = wet[g], wet[g] - experiment[g]
            rows.append(row)
            print(f"{dim}-D dx = {dx:g} m ({particles} particles): " + ", ".join(
                f"{g} wet at {wet[g]:.3f} s ({1000 * (wet[g] - experiment[g]):+.0f} ms)" for g in GAUGES), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out / "front_arrival.csv", index=False)
    print(f"wrote {args.out / 'front_arrival.csv'}")


if __name__ == "__main__":
    main()
