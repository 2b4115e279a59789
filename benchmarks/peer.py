"""Cost per particle-step of mpsval against a peer code, PySPH, on a 2-D dam break.

What is compared: wall-clock microseconds per particle per time step of the time loop,
``loop seconds / (steps * particles)``, where ``particles`` counts every particle array the code
carries (fluid and wall/dummy), at equal OpenMP thread count (1 and 2 by default,
``OMP_WAIT_POLICY=PASSIVE``). The ratio printed is mpsval / PySPH: below 1 means mpsval is
cheaper per particle-step.

mpsval: the 2-D Lobovsky dam break with cmps-hs at dx = 5 mm (9,480 particles), run in this
process through ``benchmarks/solver.py``'s ``run()``, which times the ``sim.step()`` loop only.

PySPH: its own example ``pysph.examples.dam_break_2d`` with ``--scheme iisph --openmp``, run in
the separate virtual environment ``.venv-peer`` (``make bench-peer`` builds it from
``benchmarks/peer-requirements.txt``). The example is run through a thin subclass (this file,
re-run with the peer interpreter, see ``_drive_pysph``) for two reasons:

* the example's ``--dx`` moves the particles but leaves their smoothing length and mass at the
  module defaults for dx = 0.03 (h = 0.039, m = 0.9); at a finer dx that makes every particle
  see about three times too many neighbours and the run blows up within a few steps. The
  subclass sets h = hdx * dx and m = rho0 * dx**2 after the example has built its particles;
  nothing else of the example (geometry, scheme, kernel, time step rule) is changed;
* it reads PySPH's own step counter (``solver.count``) and end time once the run is done,
  since with ``--disable-output`` PySPH writes no file that records them.

The PySPH spacing (default 0.0175 m) is chosen so that its particle count (fluid + 4 wall
layers of its 4 m x 4 m tank) is within 15 % of mpsval's; the run stops if it is not.

Where the PySPH figures come from, all PySPH's own: particle counts from the "No of
particles" block of its log file; the loop time from its info file's ``cpu_time`` (despite the
name a ``time.time()`` wall-clock difference around ``solver.solve()``, the same figure the log
prints as "Run took"); the step count from ``solver.count``. Compiling the generated code
happens in PySPH's setup, outside that interval, and a one-step warm-up run first does the
compilation so the measured runs start from a filled cache. The loop time also holds one
extra acceleration evaluation that PySPH makes before its first step, an overestimate of about
1/steps (0.1 % at 1000 steps), which is left in rather than cancelled by subtracting a shorter
run, because the difference of two runs would time a later stretch of the flow than mpsval's
steps 1..N.

The codes step differently (IISPH with an adaptive CFL step vs mpsval's own step rule), so the
same number of steps covers a similar but not equal stretch of physical time: both are printed.
The machine may be shared: ratios within one run are what count.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DRIVER_COMMAND = "pysph-driver"
PYSPH_NAME = "dam_break_2d"
DRIVER_RESULT = "driver_result.json"
MAX_COUNT_MISMATCH = 0.15


@dataclass
class Measurement:
    code: str
    threads: int
    particles: int
    steps: int
    loop_seconds: float
    us_per_particle_step: float
    t_end: float

    @property
    def mean_dt(self) -> float:
        return self.t_end / self.steps


def _drive_pysph(pysph_args: list[str]) -> None:
    """Run PySPH's dam_break_2d example (in the peer venv) with h and m made consistent with --dx."""
    from pysph.examples.dam_break_2d import DamBreak2D
    from pysph.examples.dam_break_2d import ro as rest_density

    class ConsistentDamBreak2D(DamBreak2D):
        def create_particles(self):  # type: ignore[no-untyped-def]
            arrays = super().create_particles()
            for array in arrays:
                array.h[:] = self.h
                array.m[:] = rest_density * self.dx**2
            return arrays

    app = ConsistentDamBreak2D(fname=PYSPH_NAME)
    app.run(pysph_args)
    result = {"steps": int(app.solver.count), "t_end": float(app.solver.t)}
    Path(app.output_dir, DRIVER_RESULT).write_text(json.dumps(result))


def _particles_from_log(log_text: str) -> dict[str, int]:
    block = log_text.split("No of particles:", 1)
    if len(block) < 2:
        raise RuntimeError("PySPH log has no 'No of particles' block")
    counts: dict[str, int] = {}
    for line in block[1].splitlines()[1:]:
        match = re.fullmatch(r"\s+(\w+): (\d+)\s*", line)
        if match is None:
            break
        counts[match.group(1)] = int(match.group(2))
    counts.pop("Total", None)
    if not counts:
        raise RuntimeError("PySPH log lists no particle arrays")
    return counts


def run_pysph(peer_python: Path, threads: int, steps: int, dx: float, out_dir: Path) -> Measurement:
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in (f"{PYSPH_NAME}.info", f"{PYSPH_NAME}.log", DRIVER_RESULT):
        (out_dir / stale).unlink(missing_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    # PySPH and compyle keep generated code and their config under $HOME: a home of its own under
    # build/ keeps a user's ~/.compyle/config.py (compiler flags) out of the measurement
    home = out_dir.parent / "home"
    home.mkdir(parents=True, exist_ok=True)
    env["HOME"] = str(home)
    command = [str(peer_python), str(Path(__file__).resolve()), DRIVER_COMMAND,
               "--scheme", "iisph", "--dx", repr(dx), "--openmp", "--max-steps", str(steps),
               "--disable-output", "--quiet", "--directory", str(out_dir)]
    completed = subprocess.run(command, check=False, env=env, cwd=out_dir, capture_output=True, text=True)
    if completed.returncode != 0:
        sys.stderr.write(completed.stdout + completed.stderr)
        raise RuntimeError(f"PySPH run failed (exit {completed.returncode}): {' '.join(command)}")
    info = json.loads((out_dir / f"{PYSPH_NAME}.info").read_text())
    if not info.get("completed"):
        raise RuntimeError(f"PySPH reports the run in {out_dir} as not completed")
    driver = json.loads((out_dir / DRIVER_RESULT).read_text())
    particles = sum(_particles_from_log((out_dir / f"{PYSPH_NAME}.log").read_text()).values())
    seconds = float(info["cpu_time"])
    done = int(driver["steps"])
    return Measurement("PySPH", threads, particles, done, seconds, seconds * 1e6 / (done * particles),
                       float(driver["t_end"]))


def run_mpsval(solver: str, threads: int, steps: int, dx: float) -> Measurement:
    benchmarks = str(Path(__file__).resolve().parent)
    if benchmarks not in sys.path:
        sys.path.insert(0, benchmarks)
    # imported late: mpsval reads OMP_* when it loads, after main() has set them
    from solver import run

    # from the first step, as PySPH's loop is timed
    result = run(solver, threads, steps, dx, warmup=0)
    n = int(result["n"])
    us = float(result["us"])
    return Measurement(f"mpsval ({solver})", threads, n, steps, us * steps * n / 1e6, us,
                       float(result.get("time", float("nan"))))


def _print_table(rows: list[Measurement], ratios: dict[int, float]) -> None:
    header = (f"{'code':<14}{'thr':>4}{'particles':>11}{'steps':>7}{'loop s':>9}"
              f"{'us/p-step':>11}{'t end (s)':>11}{'mean dt (s)':>13}")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r.code:<14}{r.threads:>4}{r.particles:>11d}{r.steps:>7d}{r.loop_seconds:>9.2f}"
              f"{r.us_per_particle_step:>11.2f}{r.t_end:>11.4f}{r.mean_dt:>13.3e}")
    print()
    for threads, ratio in ratios.items():
        print(f"ratio mpsval/PySPH at {threads} thread{'s' if threads > 1 else ''}: {ratio:.2f}")
    print("(cost per particle-step; ratio < 1 means mpsval is cheaper)")


def _write_csv(path: Path, rows: list[Measurement], ratios: dict[int, float]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fields = [*asdict(rows[0]).keys(), "mean_dt", "ratio_mpsval_over_pysph"]
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        for r in rows:
            writer.writerow({**asdict(r), "mean_dt": r.mean_dt, "ratio_mpsval_over_pysph": ratios[r.threads]})


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == [DRIVER_COMMAND]:
        _drive_pysph(argv[1:])
        return
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1000, help="time steps for each code and thread count")
    parser.add_argument("--threads", default="1,2", help="comma-separated OpenMP thread counts")
    parser.add_argument("--mpsval-solver", default="amg", help="mpsval PPE solver (default amg, mpsval's default)")
    parser.add_argument("--mpsval-dx", type=float, default=0.005)
    parser.add_argument("--pysph-dx", type=float, default=0.0175,
                        help="PySPH particle spacing, chosen to match mpsval's particle count")
    parser.add_argument("--peer-python", type=Path, default=ROOT / ".venv-peer" / "bin" / "python")
    parser.add_argument("--work-dir", type=Path, default=ROOT / "build" / "peer")
    parser.add_argument("--csv", type=Path, default=ROOT / "reports" / "bench" / "peer.csv")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be at least 1")
    if not args.peer_python.exists():
        parser.error(f"{args.peer_python} is missing: run `make bench-peer`, which builds the PySPH venv")
    thread_counts = [int(t) for t in args.threads.split(",")]
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    work_dir: Path = args.work_dir.resolve()

    print(f"warm-up: PySPH compiles its generated code (dx = {args.pysph_dx} m, 1 step)", flush=True)
    run_pysph(args.peer_python, 1, 1, args.pysph_dx, work_dir / "warmup")

    rows: list[Measurement] = []
    for threads in thread_counts:
        print(f"{threads} thread(s): PySPH, {args.steps} steps ...", flush=True)
        rows.append(run_pysph(args.peer_python, threads, args.steps, args.pysph_dx, work_dir / f"pysph-{threads}t"))
        print(f"{threads} thread(s): mpsval, {args.steps} steps ...", flush=True)
        rows.append(run_mpsval(args.mpsval_solver, threads, args.steps, args.mpsval_dx))
        pysph, mpsval = rows[-2], rows[-1]
        mismatch = abs(pysph.particles - mpsval.particles) / mpsval.particles
        if mismatch > MAX_COUNT_MISMATCH:
            raise SystemExit(f"particle counts differ by {mismatch:.0%} (PySPH {pysph.particles}, mpsval "
                             f"{mpsval.particles}): pick another --pysph-dx")
        if pysph.steps != args.steps:
            print(f"note: PySPH stopped at its end time after {pysph.steps} steps", flush=True)
    ratios = {t: next(r for r in rows if r.threads == t and r.code != "PySPH").us_per_particle_step
              / next(r for r in rows if r.threads == t and r.code == "PySPH").us_per_particle_step
              for t in thread_counts}

    print()
    print(f"2-D dam break, cost per particle-step at equal OpenMP threads, OMP_WAIT_POLICY="
          f"{os.environ['OMP_WAIT_POLICY']}")
    print(f"mpsval: Lobovsky, cmps-hs, PPE {args.mpsval_solver}, dx = {args.mpsval_dx} m;  PySPH "
          f"dam_break_2d example, IISPH, dx = {args.pysph_dx} m")
    _print_table(rows, ratios)
    _write_csv(args.csv, rows, ratios)
    print(f"written: {args.csv}")


if __name__ == "__main__":
    main()
