"""Particle distributions for the operator verification, reproducible from fixed seeds.

Particles fill the box [0, L]^dim at the centres of a square/cubic grid of spacing l0 = L / N
(so the box edge lies l0/2 outside the outermost particles), optionally moved by a uniform
jitter of +-alpha l0 per coordinate. Refinement keeps L and re/l0 fixed and raises N.

The box side is L = 3: for N = 2^a 3^b (b <= 1) the spacing 3/N is a binary fraction, so lattice
positions, their differences and the lattice distances l0 sqrt(k) are exact in double precision.
A neighbour at exactly r = re (re/l0 = 4: the points (4, 0), (0, 4), ...) is then excluded, as in
the reference-lattice sums. With a spacing that is not a binary fraction, round-off lets about
half of those neighbours in, which matters for the operators whose weight does not vanish at re
(Eqs. 18 and 25); :func:`mpsval.vv.convergence.consistency` measures that separately.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: base seed of every random distribution in the V&V campaign
SEED = 20080909

#: side of the verification box (see the module docstring)
BOX = 3.0

#: jitter amplitudes alpha of the perturbed lattices: each coordinate moves by up to +-alpha l0
JITTERS = (0.05, 0.1, 0.25)

#: steps of the hydrostatic settling run that produces the relaxed distribution
RELAX_STEPS = 30


@dataclass(frozen=True)
class Distribution:
    """A named particle arrangement: the regular lattice (jitter 0) or a perturbed one."""

    name: str
    jitter: float

    def positions(self, dim: int, per_side: int, length: float = BOX) -> np.ndarray:
        return lattice(dim, per_side, length, self.jitter)


@dataclass(frozen=True)
class RelaxedDistribution(Distribution):
    """The fluid particles of a water column that fills the box, after RELAX_STEPS steps of the
    solver (cmps preset) settling under gravity from the regular lattice, in a tank with walls on
    every side and the bottom (in 2-D or 3-D). Its jitter is NaN: the disorder is the solver's, not a
    set amplitude."""

    def positions(self, dim: int, per_side: int, length: float = BOX) -> np.ndarray:
        from mpsval.cases import Case
        from mpsval.cases.geometry import Box, Rectangle, Tank
        from mpsval.method.options import method_options
        from mpsval.method.step import Simulation

        if dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim!r}")
        l0 = length / per_side
        column = Rectangle(0.0, 0.0, length, length) if dim == 2 else Box(0.0, 0.0, 0.0, length, length, length)
        tank = Tank(length, 2.0 * length, None if dim == 2 else length)
        case = Case(name="settling", description="hydrostatic settling for the relaxed distribution",
                    fluid=(column,), dx=l0, t_end=1.0, tank=tank)
        sim = Simulation(case, method_options("cmps"), l0)
        sim.advance(math.inf, max_steps=RELAX_STEPS)
        return np.ascontiguousarray(sim.particles.pos[: sim.n_fluid])


def distributions() -> tuple[Distribution, ...]:
    return ((Distribution("regular", 0.0),) + tuple(Distribution(f"perturbed-{a:.2f}", a) for a in JITTERS)
            + (RelaxedDistribution("relaxed", float("nan")),))


def lattice(dim: int, per_side: int, length: float = BOX, jitter: float = 0.0) -> np.ndarray:
    """(per_side**dim, dim) positions at the cell centres of the box [0, length]^dim, moved by a
    uniform jitter of +-jitter*l0 per coordinate. The seed depends on (dim, per_side, jitter), so
    every level of every distribution is reproducible on its own."""
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    l0 = length / per_side
    axis = (np.arange(per_side, dtype=np.float64) + 0.5) * l0
    pos = np.stack(np.meshgrid(*[axis] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    if jitter > 0.0:
        rng = np.random.default_rng([SEED, dim, per_side, round(jitter * 1000)])
        pos = pos + rng.uniform(-jitter * l0, jitter * l0, size=pos.shape)
    return np.ascontiguousarray(pos)


def interior(pos: np.ndarray, length: float, margin: float) -> np.ndarray:
    """Mask of the particles farther than ``margin`` from every face of the box [0, length]^dim."""
    distance_to_edge = np.minimum(pos, length - pos).min(axis=1)
    return distance_to_edge > margin


def random_cloud(dim: int, count: int, seed: int) -> np.ndarray:
    """``count`` points uniformly at random in the unit box (a Poisson cloud: no lattice left)."""
    rng = np.random.default_rng([SEED, dim, count, seed])
    return np.ascontiguousarray(rng.uniform(0.0, 1.0, size=(count, dim)))
