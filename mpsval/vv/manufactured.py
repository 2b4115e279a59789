"""Manufactured fields with exact derivatives, in 2-D and 3-D.

Every field is a sympy expression in the coordinates; its gradient, Laplacian, divergence and
stress divergence are differentiated symbolically and turned into NumPy functions, so the
"exact" side of every verification is exact to round-off (no finite differences).

Two families:

- smooth fields (sines and cosines of generic, non-aligned arguments) for the convergence
  study: no lattice symmetry makes their errors vanish by accident;
- polynomial fields (linear, quadratic) for the consistency ratios: on a regular lattice the
  discrete operators are exact for them when, and only when, their lattice sums are consistent.

The smooth fields vary over the length FIELD_LENGTH (their arguments change by about one radian
across it), the side of the verification box, so the three finest levels of the study (re at
most 0.5 in 3-D) are close to the asymptotic range.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy as sp

COORDINATES = sp.symbols("x y z", real=True)

#: length over which the smooth fields change by about one radian (the side of the box of
#: mpsval.vv.distributions)
FIELD_LENGTH = 3.0


def _coordinates(dim: int) -> tuple[sp.Symbol, ...]:
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    return COORDINATES[:dim]


def _scaled_coordinates(dim: int) -> tuple[sp.Expr, ...]:
    return tuple(c / FIELD_LENGTH for c in _coordinates(dim))


def _rotated_gradient(psi: sp.Expr, dim: int) -> tuple[sp.Expr, sp.Expr]:
    """(d psi/dy, -d psi/dx): divergence-free for any stream function psi."""
    x, y = _coordinates(dim)
    return sp.diff(psi, y), -sp.diff(psi, x)


def _curl(potential) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """curl A, divergence-free for any vector potential A."""
    x, y, z = COORDINATES
    ax, ay, az = potential
    return sp.diff(az, y) - sp.diff(ay, z), sp.diff(ax, z) - sp.diff(az, x), sp.diff(ay, x) - sp.diff(ax, y)


def _numeric(exprs, dim: int):
    """A NumPy function of an (n, dim) position array returning (n,) for one expression or
    (n, m) for a sequence; constant expressions broadcast."""
    single = isinstance(exprs, sp.Expr)
    functions = [sp.lambdify(_coordinates(dim), e, modules="numpy") for e in ([exprs] if single else exprs)]

    def evaluate(pos: np.ndarray) -> np.ndarray:
        columns = [np.broadcast_to(np.asarray(f(*pos.T), dtype=np.float64), (len(pos),)) for f in functions]
        return columns[0].copy() if single else np.ascontiguousarray(np.stack(columns, axis=1))

    return evaluate


@dataclass(frozen=True)
class ScalarField:
    """A scalar phi(x) with its exact gradient and Laplacian."""

    name: str
    dim: int
    expr: sp.Expr

    @cached_property
    def value(self):
        return _numeric(self.expr, self.dim)

    @cached_property
    def gradient(self):
        return _numeric([sp.diff(self.expr, c) for c in _coordinates(self.dim)], self.dim)

    @cached_property
    def laplacian(self):
        return _numeric(sum(sp.diff(self.expr, c, 2) for c in _coordinates(self.dim)), self.dim)


@dataclass(frozen=True)
class VectorField:
    """A velocity u(x) with its exact divergence, vector Laplacian and the divergence of the
    viscous stress for unit viscosity, div(2 S) = lap u + grad(div u), S = (grad u + grad u^T)/2.
    Each is a function of an (n, dim) position array."""

    name: str
    dim: int
    exprs: tuple[sp.Expr, ...]

    def __post_init__(self):
        if len(self.exprs) != self.dim:
            raise ValueError(f"{self.name}: {len(self.exprs)} components for dim = {self.dim}")

    @cached_property
    def _divergence_expr(self) -> sp.Expr:
        return sp.simplify(sum(sp.diff(u, c) for u, c in zip(self.exprs, _coordinates(self.dim), strict=False)))

    @cached_property
    def value(self):
        return _numeric(list(self.exprs), self.dim)

    @cached_property
    def divergence(self):
        return _numeric(self._divergence_expr, self.dim)

    @cached_property
    def laplacian(self):
        coords = _coordinates(self.dim)
        return _numeric([sum(sp.diff(u, c, 2) for c in coords) for u in self.exprs], self.dim)

    @cached_property
    def stress_divergence(self):
        coords = _coordinates(self.dim)
        u = self.exprs
        return _numeric([sum(sp.diff(sp.diff(u[a], coords[b]) + sp.diff(u[b], coords[a]), coords[b])
                             for b in range(self.dim)) for a in range(self.dim)], self.dim)

    @property
    def is_solenoidal(self) -> bool:
        return self._divergence_expr == 0


def smooth_scalar(dim: int) -> ScalarField:
    """phi = sin(1.3 x + 0.4 y + 0.3) cos(1.1 y - 0.5 x + 0.7) [cos(0.9 z + 0.3 x + 0.2)], x in
    units of FIELD_LENGTH."""
    x, y, *rest = _scaled_coordinates(dim)
    expr = sp.sin(1.3 * x + 0.4 * y + 0.3) * sp.cos(1.1 * y - 0.5 * x + 0.7)
    if rest:
        expr = expr * sp.cos(0.9 * rest[0] + 0.3 * x + 0.2)
    return ScalarField("smooth", dim, expr)


def linear_scalar(dim: int) -> ScalarField:
    """phi = 0.7 + x - 2 y [+ 0.5 z]: gradient (1, -2 [, 0.5])."""
    coords = _coordinates(dim)
    return ScalarField("linear", dim, 0.7 + sum(g * c for g, c in zip((1.0, -2.0, 0.5), coords, strict=False)))


def quadratic_scalar(dim: int) -> ScalarField:
    """A quadratic with off-diagonal Hessian and a linear part: Laplacian 2 (1.5 + 0.5 [+ 1])."""
    x, y, *rest = _coordinates(dim)
    expr = 1.5 * x**2 + 0.5 * y**2 + 0.8 * x * y - 0.3 * x + 0.2 * y + 1.0
    if rest:
        z = rest[0]
        expr = expr + z**2 - 0.6 * y * z + 0.4 * z
    return ScalarField("quadratic", dim, expr)


def smooth_velocity(dim: int) -> VectorField:
    """A compressible velocity of sines and cosines (div u varies in space), x in units of
    FIELD_LENGTH."""
    x, y, *rest = _scaled_coordinates(dim)
    if not rest:
        return VectorField("smooth", dim, (sp.sin(1.2 * x + 0.5 * y + 0.1), sp.cos(0.6 * x - 1.1 * y + 0.4)))
    z = rest[0]
    return VectorField("smooth", dim, (sp.sin(1.2 * x + 0.5 * y + 0.1) * sp.cos(0.4 * z),
                                       sp.cos(0.6 * x - 1.1 * y + 0.4 * z + 0.4),
                                       sp.sin(0.9 * z - 0.3 * x + 0.8) * sp.cos(0.5 * y)))


def smooth_solenoidal_velocity(dim: int) -> VectorField:
    """Divergence-free by construction: u = (d psi/dy, -d psi/dx) in 2-D, u = curl A in 3-D.
    The wavevectors are not aligned with the axes and have unequal components, so that
    d^2 u_a / dx_a^2 is not a fixed fraction of lap u_a (see viscous_sbv_normalised). x in units
    of FIELD_LENGTH inside the potentials."""
    x, y, *rest = _scaled_coordinates(dim)
    if not rest:
        psi = sp.sin(1.2 * x + 0.3 * y + 0.2) * sp.cos(0.7 * y - 0.4 * x + 0.5)
        return VectorField("solenoidal", dim, _rotated_gradient(psi, dim))
    z = rest[0]
    potential = (sp.sin(0.8 * y + 0.3 * z + 0.1), sp.cos(1.1 * z - 0.2 * x + 0.4), sp.sin(0.6 * x + 0.9 * y + 0.3))
    return VectorField("solenoidal", dim, _curl(potential))


def linear_velocity(dim: int) -> VectorField:
    """u = G x with a full, non-symmetric G and div u = tr G = 1 + 2 [+ 0.5]."""
    x, y, *rest = _coordinates(dim)
    if not rest:
        return VectorField("linear", dim, (1.0 * x + 0.3 * y + 0.1, -0.4 * x + 2.0 * y))
    z = rest[0]
    return VectorField("linear", dim, (1.0 * x + 0.3 * y - 0.2 * z + 0.1, -0.4 * x + 2.0 * y + 0.6 * z,
                                       0.5 * x - 0.1 * y + 0.5 * z))


def shear_quadratic_velocity(dim: int) -> VectorField:
    """Divergence-free quadratic with d^2 u_a/dx_a^2 = 0: u = (y^2, x^2) or (y^2, z^2, x^2)."""
    x, y, *rest = _coordinates(dim)
    if not rest:
        return VectorField("shear quadratic", dim, (y**2, x**2))
    return VectorField("shear quadratic", dim, (y**2, rest[0] ** 2, x**2))


def stream_quadratic_velocity(dim: int) -> VectorField:
    """Divergence-free quadratic with d^2 u_x/dx^2 = lap u_x / dim: u = (x^2 + y^2 [+ z^2], -2 x y [, 0])."""
    x, y, *rest = _coordinates(dim)
    if not rest:
        return VectorField("stream quadratic", dim, (x**2 + y**2, -2 * x * y))
    return VectorField("stream quadratic", dim, (x**2 + y**2 + rest[0] ** 2, -2 * x * y, sp.Integer(0)))


def compressible_quadratic_velocity(dim: int) -> VectorField:
    """u = (x^2, 0 [, 0]): div(2 S) = (4, 0 [, 0]) while lap u = (2, 0 [, 0])."""
    x, *_ = _coordinates(dim)
    return VectorField("compressible quadratic", dim, (x**2,) + (sp.Integer(0),) * (dim - 1))
