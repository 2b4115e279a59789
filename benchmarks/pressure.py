"""Pressure quality of every preset on the still hydrostatic tank (issue 12): quality and speed
outputs only, never a test.

The built-in ``hydrostatic`` case (H = 0.2 m of still water in a 0.2 m wide tank) at dx = H/40,
run from rest to t = 2 s at each preset's own default time step; the window is 1-2 s. Metrics
(definitions in mpsval/vv/metrics.py), each beside the issue-12 target and whether it is met:

- gauge step noise: std of step-to-step differences of the bottom gauge's p/(rho g H) over its
  window mean (``step_noise``), target <= 0.02;
- gauge 10 ms HF RMS: RMS of p/(rho g H) minus its centred 10 ms moving average (``hf_rms``),
  target <= 0.02 (the issue asks every noise target of both measures);
- field error: RMS over all fluid particles of (p - rho g (H - z))/(rho g H)
  (``hydrostatic_field_error``), root mean square over the snapshots of the window (every
  0.05 s), target <= 0.01;
- wall-nearest error: mean over the window of p/(rho g (H - z_w)) - 1 for the wall particle
  nearest the gauge (the result's ``pressure_nearest_wall``; z_w its height), target |e| <= 0.02;
- rms speed at 2 s over sqrt(g H) (``rms_speed``), target <= 1e-3;
- spurious free surface: mean over the window's snapshots of the fraction of fluid particles
  flagged free surface with full neighbour support (``spurious_free_surface`` with re_n),
  target <= 0.01.

The issue sets the field-error and step-noise targets for the new preset and the others for
every preset; the table applies all of them to every preset so that the rows compare. Speed: wall
seconds and microseconds per particle-step of the run (one thread unless OMP_NUM_THREADS says
otherwise; the machine is shared, so compare within one run).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/pressure.py [--presets cmps-hs ...] [--out reports/bench]

Rows are merged into ``pressure.csv`` by preset: a run of some presets keeps the others' rows.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

import numpy as np
import pandas as pd

#: (column, title, target, comparison): met when the value (its magnitude for "abs") is <= target
TARGETS = (
    ("step_noise", "gauge step noise", 0.02, "le"),
    ("hf_rms", "gauge 10 ms HF RMS", 0.02, "le"),
    ("field_error", "field error", 0.01, "le"),
    ("wall_nearest_error", "wall-nearest error", 0.02, "abs"),
    ("rms_speed", "rms u(2 s)/sqrt(gH)", 1e-3, "le"),
    ("spurious_free_surface", "spurious free surface", 0.01, "le"),
)
HEIGHT, T_END, WINDOW = 0.2, 2.0, (1.0, 2.0)


def met(value: float, target: float, rule: str) -> bool:
    return bool(np.isfinite(value) and (abs(value) if rule == "abs" else value) <= target)


def run(preset: str, per_height: int) -> dict:
    """The tank with one preset; the metrics of the module docstring and the run's cost."""
    from mpsval.cases.builtin import builtin_case
    from mpsval.kernels.constants import KIND_FLUID, KIND_WALL
    from mpsval.method.options import method_options
    from mpsval.method.simulate import simulate
    from mpsval.method.step import SimulationError
    from mpsval.vv import metrics

    case = dataclasses.replace(builtin_case("hydrostatic"), t_end=T_END, output_interval=0.05)
    dx = HEIGHT / per_height
    options = method_options(preset)
    g = float(np.linalg.norm(case.gravity))
    rho_g_h = case.rho * g * HEIGHT
    row: dict = {"preset": preset, "dx": dx, "error": ""}
    start = time.perf_counter()
    try:
        result = simulate(case, options, dx=dx, t_end=T_END)
    except SimulationError as failure:
        return {**row, "error": str(failure), "seconds": time.perf_counter() - start}
    seconds = time.perf_counter() - start
    t = result.times
    fluid = result.kind == KIND_FLUID
    first = result.snapshots[0]
    gauge = np.array(case.gauges[0].position[:2])
    walls = np.flatnonzero(result.kind == KIND_WALL)
    wall = walls[np.argmin(((first.pos[walls] - gauge) ** 2).sum(axis=1))]  # the ProbeSet rule
    p = result.probe(case.gauges[0].name) / rho_g_h
    p_wall = result.pressure_nearest_wall[:, 0] / (case.rho * g * (HEIGHT - first.pos[wall, 1]))
    in_window = (t >= WINDOW[0]) & (t <= WINDOW[1])
    snaps = [s for s in result.snapshots if WINDOW[0] <= s.time <= WINDOW[1]]
    field = [metrics.hydrostatic_field_error(s.pos[fluid, 1], s.p[fluid], case.rho, g, HEIGHT) ** 2 for s in snaps]
    re_n = options.re_n_over_l0 * dx
    spurious = [metrics.spurious_free_surface(s.pos[fluid], s.free_surface[fluid], s.pos, re_n)["fraction"]
                for s in snaps]
    last = result.snapshots[-1]
    particle_steps = len(t) * len(result.kind)
    return {**row, "step_noise": metrics.step_noise(t, p, WINDOW), "hf_rms": metrics.hf_rms(t, p, WINDOW),
            "gauge_mean": float(p[in_window].mean()), "field_error": float(np.sqrt(np.mean(field))),
            "wall_nearest_error": float(p_wall[in_window].mean() - 1.0),
            "rms_speed": metrics.rms_speed(last.vel[fluid]) / math.sqrt(g * HEIGHT),
            "spurious_free_surface": float(np.mean(spurious)), "steps": len(t), "n": len(result.kind),
            "seconds": seconds, "us_per_particle_step": 1e6 * seconds / particle_steps}


def print_table(rows: list[dict]) -> None:
    titles = ["preset"] + [title for _, title, _, _ in TARGETS] + ["steps", "us/particle-step"]
    widths = [max(len(t), 22 if i == 0 else 10) for i, t in enumerate(titles)]
    print("  ".join(f"{t:>{w}}" for t, w in zip(titles, widths, strict=True)))
    targets = ["target"] + [("|e| <= " if rule == "abs" else "<= ") + f"{target:g}" for _, _, target, rule in TARGETS]
    print("  ".join(f"{t:>{w}}" for t, w in zip(targets + ["", ""], widths, strict=True)))
    for row in rows:
        if row.get("error"):
            print(f"{row['preset']:>{widths[0]}}  failed: {row['error']}")
            continue
        cells = [row["preset"]]
        for key, _, target, rule in TARGETS:
            cells.append(f"{row[key]:.3g} {'met' if met(row[key], target, rule) else 'MISSED'}")
        cells += [str(int(row["steps"])), f"{row['us_per_particle_step']:.1f}"]
        print("  ".join(f"{c:>{w}}" for c, w in zip(cells, widths, strict=True)))


def main() -> None:
    from mpsval.method.options import PRESETS

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--presets", nargs="*", default=list(PRESETS), choices=list(PRESETS))
    parser.add_argument("--per-height", type=int, default=40, help="particles per fluid height (default 40)")
    parser.add_argument("--out", type=Path, default=Path("reports/bench"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "pressure.csv"
    rows = []
    for preset in args.presets:
        row = run(preset, args.per_height)
        for key, _, target, rule in TARGETS:
            if key in row:
                row[f"{key}_target"] = target
                row[f"{key}_met"] = met(row[key], target, rule)
        rows.append(row)
        print(f"{preset}: {row['seconds']:.0f} s {row.get('error', '')}", flush=True)
        table = pd.DataFrame(rows)
        if path.exists():  # keep the rows of presets this run did not repeat
            old = pd.read_csv(path, keep_default_na=False)
            old = old[~old["preset"].isin(table["preset"]) | ~old["dx"].isin(table["dx"])]
            table = pd.concat([old, table], ignore_index=True)
        table.to_csv(path, index=False)
    print()
    print_table(rows)
    print(f"\nwritten: {path}")


if __name__ == "__main__":
    main()
