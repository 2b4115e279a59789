"""Before and after: the solver's cost breakdown at a baseline commit against the working tree.

The baseline is checked out as a git worktree under ``build/baseline-<rev>`` and installed
(``pip install --target``, no build isolation, the main venv's build tools) beside it; then the
same measurement runs alternately in the baseline and in the working tree, ``--rounds`` times,
each in a fresh interpreter: the 2-D Lobovsky dam break with ``--preset`` (cmps-hs) at dx = 5 mm,
``--steps`` steps from the start, ``--threads`` threads (1), each code with its own default options
unless ``--option`` gives some (as ``name=value``, JSON values) to both or ``--after-option`` to the
working tree alone (an option the baseline does not have). The best round of each is printed (the
machine is shared: the least disturbed round is the closest to the code's own cost), with the
ratio: microseconds per particle-step, and what a user pays, wall seconds per simulated second,
beside the steps per simulated second.

    python benchmarks/compare.py --baseline 90df2c2
    python benchmarks/compare.py --baseline HEAD --after-option ppe_smoother='"l1-jacobi"' --threads 2
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PHASES = ("neighbours", "operators", "ppe_assembly", "ppe_solve", "python")

#: the start of every script run on either side: the baseline's mpsval when MPSVAL_BASELINE_SITE names it
IMPORT_SIDE = """
import json, os, sys, time
baseline = os.environ.get("MPSVAL_BASELINE_SITE")
if baseline:
    # the venv's editable install of the working tree sits first on sys.meta_path: step around it
    sys.meta_path[:] = [f for f in sys.meta_path if not type(f).__module__.startswith("_mpsval_editable")]
    sys.path.insert(0, baseline)
import mpsval
assert (os.path.dirname(mpsval.__file__) == os.path.join(baseline, "mpsval")) if baseline else True, mpsval.__file__
"""

#: run by each interpreter; uses only the API both sides share
MEASURE = IMPORT_SIDE + """
from mpsval.cases.builtin import builtin_case
try:
    from mpsval.kernels import compiled as fk
    from mpsval.method.options import method_options
    from mpsval.method.step import Simulation
except ImportError:  # a baseline from before mpsval.method (mpsval.options and mpsval.solver at the top)
    from mpsval import kernels as fk
    from mpsval.options import method_options
    from mpsval.solver import Simulation
steps, overrides, preset, threads = int(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3], int(sys.argv[4])
fk.set_threads(threads)
options = method_options(preset, overrides)
sim = Simulation(builtin_case("dam-break-lobovsky"), options, 0.005, on_leave="deactivate")
phases, iterations = {}, 0
start = time.perf_counter()
for _ in range(steps):
    stats = sim.step()
    iterations += stats.ppe_iterations
    for name, seconds in stats.seconds.items():
        phases[name] = phases.get(name, 0.0) + seconds
wall = time.perf_counter() - start
per = 1e6 / (steps * sim.particles.n)
print(json.dumps({"us": wall * per, "iterations": iterations / steps, "time": sim.time,
                  "wall_per_simulated_s": wall / sim.time, "steps_per_simulated_s": steps / sim.time,
                  "solver": options.ppe_solver, "tolerance": options.ppe_tolerance,
                  **{name: seconds * per for name, seconds in phases.items()}}))
"""


def install_baseline(rev: str) -> Path:
    """The baseline's package directory (built once per revision)."""
    tree = ROOT / "build" / f"baseline-{rev}"
    site = tree / "site"
    if (site / "mpsval").is_dir():
        return site
    if not tree.is_dir():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev], check=True)
    # meson and ninja are the venv's, found on PATH as under make
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-build-isolation", "--no-deps",
                    "--target", str(site), str(tree)], check=True, env=env)
    return site


def run_side(site: Path | None, script: str, args: list[str], threads: int = 1):
    """The JSON that ``script`` prints last, run with ``args`` in a fresh interpreter on one side: the
    baseline installed at ``site``, or the working tree (None)."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    env.setdefault("OMP_WAIT_POLICY", "passive")
    if site is not None:
        env["MPSVAL_BASELINE_SITE"] = str(site)
        cwd = site  # so that the working tree's mpsval/ is not found first
    else:
        env.pop("MPSVAL_BASELINE_SITE", None)
        cwd = ROOT
    done = subprocess.run([sys.executable, "-c", script, *args], env=env, cwd=cwd, capture_output=True, text=True,
                          check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{args[0]} failed ({'baseline' if site else 'working tree'}):\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure(site: Path | None, steps: int, overrides: dict, preset: str = "cmps-hs", threads: int = 1) -> dict:
    return run_side(site, MEASURE, [str(steps), json.dumps(overrides), preset, str(threads)], threads)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", required=True, help="git revision to compare against")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--option", action="append", default=[], help="name=value (JSON value), both sides")
    parser.add_argument("--after-option", action="append", default=[],
                        help="name=value (JSON value), the working tree only")
    parser.add_argument("--preset", default="cmps-hs")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    overrides, after_overrides = parse_options(args.option), parse_options(args.after_option)
    site = install_baseline(args.baseline)
    best: dict[str, dict] = {}
    for _ in range(args.rounds):
        for label, where, options in ((f"baseline {args.baseline}", site, overrides),
                                      ("working tree", None, {**overrides, **after_overrides})):
            result = measure(where, args.steps, options, args.preset, args.threads)
            if label not in best or result["us"] < best[label]["us"]:
                best[label] = result
    print(f"dam break (Lobovsky), {args.preset}, dx = 5 mm, {args.steps} steps from the start, {args.threads} "
          f"thread(s), best of {args.rounds} alternating rounds; us per particle-step by phase, and wall seconds and "
          "steps per simulated second" + (f"; working tree with {after_overrides}" if after_overrides else ""))
    header = f"{'code':<22}{'PPE solver':>11}{'tolerance':>10}{'total':>8}" + "".join(f"{p:>14}" for p in PHASES) \
        + f"{'PPE it/step':>13}{'t end (s)':>11}{'wall s/sim s':>14}{'steps/sim s':>13}"
    print(header)
    print("-" * len(header))
    for label, r in best.items():
        print(f"{label:<22}{r['solver']:>11}{r['tolerance']:>10.0e}{r['us']:>8.2f}"
              + "".join(f"{r.get(p, 0.0):>14.2f}" for p in PHASES) + f"{r['iterations']:>13.1f}{r['time']:>11.4f}"
              + f"{r['wall_per_simulated_s']:>14.1f}{r['steps_per_simulated_s']:>13.0f}")
    before, after = best.values()
    print(f"\nbaseline / working tree: {before['us'] / after['us']:.2f}x per particle-step, "
          f"{before['wall_per_simulated_s'] / after['wall_per_simulated_s']:.2f}x per simulated second")


def parse_options(items: list[str]) -> dict:
    overrides = {}
    for item in items:
        name, _, value = item.partition("=")
        overrides[name] = json.loads(value)
    return overrides


if __name__ == "__main__":
    main()
