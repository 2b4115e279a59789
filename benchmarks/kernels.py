"""Kernel speed: Fortran at 1 and 2 OpenMP threads against the NumPy twins, as ratios measured
in this one run (the machine is shared, so only ratios within a run mean anything).

A 2-D square lattice of about 200 k particles, slightly perturbed; the neighbour list is built
for re = 4.0 l0 (the Laplacian radius) and reused by every operator, as in a time step.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref

RE_N, RE_LAP = 2.1, 4.0


def lattice(per_side: int, seed: int = 0) -> np.ndarray:
    axis = np.arange(per_side, dtype=np.float64)
    pos = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    return np.ascontiguousarray(pos + np.random.default_rng(seed).uniform(-0.05, 0.05, pos.shape))


def best_time(call, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


def cases(module, pos, nbrs, p, role, n0_n, n0_l, lam):
    return {
        "neighbour search": lambda: module.neighbours(pos, RE_LAP),
        "number density": lambda: module.number_density(pos, nbrs, RE_N),
        "gradient standard": lambda: module.gradient_standard(pos, p, nbrs, RE_N, n0_n),
        "gradient cmps": lambda: module.gradient_cmps(pos, p, nbrs, RE_N, n0_n),
        "laplacian": lambda: module.laplacian(pos, p, nbrs, RE_LAP, n0_l, lam),
        "PPE assembly": lambda: module.laplacian_matrix(pos, role, p, nbrs, RE_LAP, n0_l, lam),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--per-side", type=int, default=448, help="lattice is per_side^2 particles")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    pos = lattice(args.per_side)
    n = len(pos)
    nbrs = fk.neighbours(pos, RE_LAP)
    n0_n, _ = fk.reference_lattice(2, RE_N)
    n0_l, lam = fk.reference_lattice(2, RE_LAP)
    p = np.random.default_rng(1).uniform(0.0, 1.0, n)
    nd = fk.number_density(pos, nbrs, RE_LAP)
    role = fk.ppe_roles(np.zeros(n, dtype=np.int64), nd, n0_l, 0.97)

    timings = {}
    for label, threads in (("fortran_1", 1), ("fortran_2", 2)):
        fk.set_threads(threads)
        for name, call in cases(fk, pos, nbrs, p, role, n0_n, n0_l, lam).items():
            timings.setdefault(name, {})[label] = best_time(call, args.repeats)
    for name, call in cases(ref, pos, nbrs, p, role, n0_n, n0_l, lam).items():
        timings[name]["numpy"] = best_time(call, 1)
    fk.set_threads(os.cpu_count() or 1)

    print(f"{n} particles, {nbrs.nnz / n:.1f} neighbours per particle within {RE_LAP} l0, "
          f"OMP_WAIT_POLICY={os.environ['OMP_WAIT_POLICY']}")
    header = f"{'kernel':<20}{'F 1 thr ns/part':>17}{'F 2 thr ns/part':>17}{'NumPy ns/part':>15}" \
             f"{'NumPy / F1':>12}{'F1 / F2':>9}"
    print(header)
    print("-" * len(header))
    for name, t in timings.items():
        per = {k: v / n * 1e9 for k, v in t.items()}
        print(f"{name:<20}{per['fortran_1']:>17.1f}{per['fortran_2']:>17.1f}{per['numpy']:>15.1f}"
              f"{t['numpy'] / t['fortran_1']:>12.1f}{t['fortran_1'] / t['fortran_2']:>9.2f}")


if __name__ == "__main__":
    main()
