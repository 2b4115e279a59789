"""Momentum invariants of the pairwise forces on random particle clouds.

For equal particle masses the force on i is proportional to the operator value at i, F_i =
-<grad p>_i for a pressure gradient and F_i = <nu lap u>_i for a viscous term. A method conserves
linear momentum when its pair forces are equal and opposite, and angular momentum when they are
also radial (Khayyer & Gotoh 2008, Eqs. 11-14); the sums are then zero up to round-off. The
gradient correction (Khayyer & Gotoh 2011) multiplies the pair sum of particle i by its own
matrix C_i, so a pair's forces are C_i F_ij and C_j F_ji = -C_j F_ij: neither equal and opposite
nor radial once C_i != C_j, whatever the form; its variants measure that cost. The figures are
scale-free:

    linear  = |sum_i F_i| / sum_i |F_i|,
    angular = |sum_i r_i x F_i| / sum_i |r_i| |F_i|.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import xarray as xr

from mpsval.kernels import compiled as fk
from mpsval.vv.distributions import random_cloud
from mpsval.vv.operators import Stencil, gradient_with_correction

#: CMPS must conserve both momenta to this, its pair forces being equal, opposite and radial (Khayyer &
#: Gotoh 2008, Eqs. 11-14): round-off of the pair sums is ~1e-16 relative (measured ~1e-17 to 1e-16),
#: three decades below
CONSERVED = 1e-13
#: kernel radius of the check; the cloud spacing is l0 = (volume / count)^(1/dim)
RE_OVER_L0 = 3.1


@dataclass(frozen=True)
class Method:
    """A pressure-gradient or viscosity option and the force it puts on every particle."""

    concern: str
    value: str
    force: Callable[[Cloud], np.ndarray]
    #: whether its pair forces are equal and opposite (linear) and also radial (angular)
    antisymmetric: bool
    radial: bool
    #: further options the force depends on, as (concern, value) pairs
    with_options: tuple[tuple[str, str], ...] = ()

    @property
    def name(self) -> str:
        return ",".join(f"{c}={v}" for c, v in ((self.concern, self.value), *self.with_options))


@dataclass(frozen=True)
class Cloud:
    """A random cloud (its stencil: positions, neighbours, lattice constants of its mean
    spacing) with random pressures p and velocities u."""

    stencil: Stencil
    p: np.ndarray
    u: np.ndarray

    @property
    def pos(self) -> np.ndarray:
        return self.stencil.pos

    @classmethod
    def build(cls, dim: int, count: int, seed: int) -> Cloud:
        pos = random_cloud(dim, count, seed)
        l0 = count ** (-1.0 / dim)
        rng = np.random.default_rng([seed, dim, count])
        stencil = Stencil.build(pos, fk.neighbours(pos, RE_OVER_L0 * l0), RE_OVER_L0, l0)
        return cls(stencil, rng.uniform(-1.0, 3.0, count), rng.normal(size=(count, dim)))


def _pressure_force(kernel):
    """F_i = -<grad p>_i for equal masses and unit volume."""
    return lambda c: -kernel(c.pos, c.p, c.stencil.nbrs, c.stencil.re, c.stencil.n0)


def _corrected_pressure_force(kernel):
    """F_i = -<grad p>_i with the gradient correction."""
    return lambda c: -gradient_with_correction(kernel, c.pos, c.p, c.stencil.nbrs, c.stencil.re, c.stencil.n0)


#: kernel of each gradient form whose momentum the check measures, with the pair symmetry of its forces
_GRADIENT_FORMS = (("standard", fk.gradient_standard, False, False), ("cmps", fk.gradient_cmps, True, True),
                   ("cmps-corrected", fk.gradient_cmps_corrected, True, True),
                   ("difference", fk.gradient_difference, False, False))

METHODS: tuple[Method, ...] = (
    *(Method("gradient", form, _pressure_force(kernel), antisymmetric, radial)
      for form, kernel, antisymmetric, radial in _GRADIENT_FORMS),
    *(Method("gradient", form, _corrected_pressure_force(kernel), False, False, (("gradient_correction", "gc"),))
      for form, kernel, _, _ in _GRADIENT_FORMS),
    Method("viscosity", "laplacian",
           lambda c: fk.laplacian(c.pos, c.u, c.stencil.nbrs, c.stencil.re, c.stencil.n0, c.stencil.lam), True, False),
    Method("viscosity", "sbv",
           lambda c: fk.viscous_sbv(c.pos, c.u, c.stencil.nbrs, c.stencil.re, c.stencil.n0, 1.0), True, False),
    Method("viscosity", "sbv-normalised",
           lambda c: fk.viscous_sbv_normalised(c.pos, c.u, c.stencil.nbrs, c.stencil.re, c.stencil.sum_inv_r, 1.0),
           True, False),
)


def _moment(pos: np.ndarray, force: np.ndarray) -> np.ndarray:
    """r x F per particle: a scalar in 2-D, a vector in 3-D, as (n, 1) or (n, 3)."""
    if pos.shape[1] == 2:
        return (pos[:, 0] * force[:, 1] - pos[:, 1] * force[:, 0])[:, None]
    return np.cross(pos, force)


def invariants(pos: np.ndarray, force: np.ndarray) -> tuple[float, float]:
    """(linear, angular) momentum figures of the forces (see the module docstring)."""
    magnitude = np.linalg.norm(force, axis=1)
    linear = np.linalg.norm(force.sum(axis=0)) / magnitude.sum()
    angular = np.linalg.norm(_moment(pos, force).sum(axis=0)) / (np.linalg.norm(pos, axis=1) * magnitude).sum()
    return float(linear), float(angular)


def conservation(particles: dict[int, int], seed: int = 1) -> xr.Dataset:
    """The two invariants of every method on a random cloud of ``particles[dim]`` particles."""
    dims = sorted(particles)
    values = np.zeros((len(dims), len(METHODS), 2))
    for d, dim in enumerate(dims):
        cloud = Cloud.build(dim, particles[dim], seed)
        for m, method in enumerate(METHODS):
            values[d, m] = invariants(cloud.pos, method.force(cloud))
    names = [m.name for m in METHODS]
    pair = ("space_dim", "method")
    return xr.Dataset(
        {
            "pairwise_linear_momentum": (pair, values[:, :, 0], {
                "long_name": "|sum F_i| / sum |F_i| on a random cloud", "units": "1"}),
            "pairwise_angular_momentum": (pair, values[:, :, 1], {
                "long_name": "|sum r_i x F_i| / sum |r_i| |F_i| on a random cloud", "units": "1"}),
            "concern": ("method", [m.concern for m in METHODS]),
            "option_value": ("method", [m.value for m in METHODS]),
            "with_options": ("method", [", ".join(f"{c} = {v}" for c, v in m.with_options) for m in METHODS], {
                "long_name": "further options of the method (gradient_correction = gc: Khayyer & Gotoh 2011)"}),
            "pairs_antisymmetric": ("method", np.array([m.antisymmetric for m in METHODS], dtype=np.int8), {
                "flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": "no yes"}),
            "pairs_radial": ("method", np.array([m.radial for m in METHODS], dtype=np.int8), {
                "flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": "no yes"}),
            "particles": ("space_dim", np.array([particles[d] for d in dims], dtype=np.int64)),
            "conserved_bound": ((), CONSERVED, {
                "long_name": "a figure at or below this counts as conserved (three decades above the ~1e-16 round-off of the pair sums)"}),
        },
        coords={"space_dim": dims, "method": names},
        attrs={"cloud": "uniform random positions in the unit box, p ~ U(-1, 3), u ~ N(0, 1)",
               "re_over_l0": RE_OVER_L0, "seed": seed},
    )
