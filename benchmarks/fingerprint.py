"""Bitwise fingerprints of the solver and of the verification, at a baseline commit and in the working tree.

A refactor that claims to change no behaviour must leave these equal:

- the SHA-1 of p, pos and vel after ``--steps`` (100) steps of the 2-D Lobovsky dam break at dx = 5 mm,
  for every preset (each code's own presets and defaults);
- the SHA-1 of every variable of the verification archive groups (the quick profile's consistency
  ratios, convergence study with its assessment, and momentum invariants).

The baseline is installed as in ``benchmarks/compare.py`` (a git worktree under ``build/``). Each side runs
in a fresh interpreter, one preset at a time, and the table says equal or DIFFERENT per line; the exit
status is 1 if any line differs.

    python benchmarks/fingerprint.py --baseline 1525cdc
"""

from __future__ import annotations

import argparse
import sys

from compare import IMPORT_SIDE, install_baseline, run_side

#: run by each interpreter, on the side compare.IMPORT_SIDE picks
FINGERPRINT = IMPORT_SIDE + """
import hashlib
import numpy as np
what, steps = sys.argv[1], int(sys.argv[2])

def sha1(*arrays):
    digest = hashlib.sha1()
    for array in arrays:
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()

if what == "presets":
    from mpsval.method.options import PRESETS
    print(json.dumps(sorted(PRESETS)))
elif what == "verification":
    import xarray as xr
    from mpsval.vv import convergence as cv
    from mpsval.vv.campaign import PROFILES
    from mpsval.vv.conservation import conservation
    profile = PROFILES["quick"]
    ratios = cv.consistency(sorted(profile.per_side), profile.re_over_l0)
    assessed = cv.assess(xr.merge([cv.convergence(cv.Levels(profile.per_side), profile.re_over_l0), ratios]))
    groups = {"convergence": assessed, "conservation": conservation(profile.cloud_particles)}
    print(json.dumps({f"{group}/{name}": sha1(ds[name].values) for group, ds in groups.items()
                      for name in sorted(ds.variables)}))
else:
    from mpsval.cases.builtin import builtin_case
    from mpsval.method.options import method_options
    from mpsval.method.step import Simulation
    sim = Simulation(builtin_case("dam-break-lobovsky"), method_options(what), 0.005, on_leave="deactivate")
    for _ in range(steps):
        sim.step()
    part = sim.particles
    print(json.dumps({what: sha1(part.p, part.pos, part.vel)}))
"""


def fingerprint(site, what: str, steps: int) -> dict | list:
    return run_side(site, FINGERPRINT, [what, str(steps)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", required=True, help="git revision to compare against")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--skip-verification", action="store_true", help="the presets only")
    args = parser.parse_args()
    site = install_baseline(args.baseline)
    presets = fingerprint(site, "presets", 0)
    if presets != fingerprint(None, "presets", 0):
        print(f"the presets differ: baseline {presets}, working tree {fingerprint(None, 'presets', 0)}")
        sys.exit(1)
    rows = []
    for what in presets + ([] if args.skip_verification else ["verification"]):
        before, after = fingerprint(site, what, args.steps), fingerprint(None, what, args.steps)
        rows += [(key, before.get(key, "-"), after.get(key, "-")) for key in sorted(set(before) | set(after))]
    width = max(len(key) for key, _, _ in rows)
    print(f"dam break (Lobovsky), dx = 5 mm, {args.steps} steps, 1 thread: SHA-1 of p, pos, vel; verification: "
          f"SHA-1 of each variable of the quick profile's groups\n{'what':<{width}}  {'baseline ' + args.baseline:<42}"
          f"{'working tree':<42}")
    for key, before, after in rows:
        print(f"{key:<{width}}  {before:<42}{after:<42}{'equal' if before == after else 'DIFFERENT'}")
    different = sum(before != after for _, before, after in rows)
    print(f"\n{len(rows) - different} of {len(rows)} equal")
    sys.exit(1 if different else 0)


if __name__ == "__main__":
    main()
