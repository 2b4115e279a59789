"""Cases: geometry, fluid, gravity, initial velocity, gauges, wall profile, wall motion and run length (2-D).

A :class:`Case` holds only plain values, so that a case file (TOML) maps onto it one to one.
Built-in cases are in :mod:`mpsval.cases.builtin`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mpsval.cases.geometry import Particles, Shape, Tank, build_particles
from mpsval.cases.motion import Motion

#: what to do with a fluid particle that leaves the domain
ON_LEAVE = ("stop", "deactivate")

#: how a gauge turns particle pressures into one reading (mpsval.method.probes applies it)
SAMPLING_RULE = "mean-within-radius"
SAMPLING_DESCRIPTION = ("mean pressure of the wall and fluid particles within radius of the gauge point "
                        "(0 when none is there); pressure_nearest_wall: the wall particle nearest to the gauge; "
                        "n_fluid_within_radius: the fluid particles among those averaged (0: the gauge is dry)")


@dataclass(frozen=True)
class Gauge:
    """A pressure gauge at ``position`` (x, z), sampled with the rule of mpsval.probes within
    ``radius_over_l0`` particle spacings."""

    name: str
    position: tuple[float, float]
    radius_over_l0: float = 2.0


#: the side of a wall profile's wall the fluid is on: the direction from the wall into the fluid
WALL_SIDES = ("-x", "+x")


@dataclass(frozen=True)
class WallProfile:
    """The impacted wall whose measures a run records (mpsval.method.wall_profile defines them): the
    vertical wall surface x = ``x`` with the fluid on its ``fluid_side``, gauges every l0 from the bed
    z = ``bed`` up to ``bed + height``, the near-wall band ``band_over_l0`` spacings wide, and the
    run-up jet: the wall-attached fluid above ``bed + jet_level``. Lengths in m."""

    x: float
    fluid_side: str
    height: float
    jet_level: float
    bed: float = 0.0
    band_over_l0: float = 2.0
    radius_over_l0: float = 2.0

    @property
    def into_fluid(self) -> float:
        """+1 when the fluid lies at x > the wall, -1 when at x < it."""
        return 1.0 if self.fluid_side == "+x" else -1.0


@dataclass(frozen=True)
class Case:
    """A 2-D free-surface case. Lengths in m, times in s, SI units throughout."""

    name: str
    description: str
    fluid: tuple[Shape, ...]
    dx: float
    t_end: float
    tank: Tank | None = None
    walls: tuple[Shape, ...] = ()
    #: the prescribed motion of each wall block (mpsval.cases.motion), None for a fixed one; () = all fixed
    wall_motion: tuple[Motion | None, ...] = ()
    gravity: tuple[float, float] = (0.0, -9.81)
    rho: float = 1000.0
    nu: float = 1.0e-6
    #: initial fluid velocity u = A x + b
    velocity_gradient: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    velocity_offset: tuple[float, float] = (0.0, 0.0)
    gauges: tuple[Gauge, ...] = ()
    output_interval: float = 0.01
    #: region the particles may occupy (xmin, zmin, xmax, zmax); None = the geometry's bounds
    #: with a margin of a quarter of its size
    domain: tuple[float, float, float, float] | None = None
    references: str = ""
    notes: str = ""
    #: method preset and per-field option overrides used when the run does not name others
    method: str = "cmps-hs"
    options: dict = field(default_factory=dict)
    #: a fluid particle leaving the domain stops the run ("stop") or is frozen and counted ("deactivate")
    on_leave: str = "stop"
    #: the impacted wall whose pressure profile, depth, force and run-up jet the run records
    wall_profile: WallProfile | None = None

    def fluid_top(self) -> float:
        """The highest z of the fluid at the start (m)."""
        return max(shape.bounds()[3] for shape in self.fluid)

    def motion_of(self, k: int) -> Motion | None:
        """The motion of wall block k (None: fixed)."""
        return self.wall_motion[k] if k < len(self.wall_motion) else None

    def geometry_bounds(self) -> tuple[float, float, float, float]:
        boxes = [shape.bounds() for shape in self.fluid + self.walls]
        if self.tank is not None:
            boxes.append((0.0, 0.0, self.tank.width, self.tank.height))
        lo = np.min([b[:2] for b in boxes], axis=0)
        hi = np.max([b[2:] for b in boxes], axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def domain_bounds(self) -> tuple[float, float, float, float]:
        if self.domain is not None:
            return self.domain
        x0, z0, x1, z1 = self.geometry_bounds()
        mx, mz = 0.25 * (x1 - x0), 0.25 * (z1 - z0)
        return x0 - mx, z0 - mz, x1 + mx, z1 + mz

    def initial_velocity(self, x: np.ndarray, z: np.ndarray):
        (a, b), (c, d) = self.velocity_gradient
        return a * x + b * z + self.velocity_offset[0], c * x + d * z + self.velocity_offset[1]


def moving_walls(case: Case) -> tuple[Motion, ...]:
    """The motions of the moving wall blocks, in the order of Particles.moving_block."""
    return tuple(motion for k in range(len(case.walls)) if (motion := case.motion_of(k)) is not None)


def build(case: Case, dx: float, layers: int) -> Particles:
    """Particles of the case at spacing dx with ``layers`` wall + dummy layers; the particles of
    the k-th moving wall block (:func:`moving_walls`) have moving_block = k."""
    fixed = tuple(wall for k, wall in enumerate(case.walls) if case.motion_of(k) is None)
    moving = tuple(wall for k, wall in enumerate(case.walls) if case.motion_of(k) is not None)
    solids = fixed + (case.tank.solid() if case.tank is not None else ())
    return build_particles(dx, case.fluid, solids, case.geometry_bounds(), layers, case.initial_velocity, moving)
