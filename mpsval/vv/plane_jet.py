"""The exact answer of the plane jet striking a wall, the built-in case ``plane-jet``: free-streamline
theory of a 2-D jet of thickness b and speed U normal to an infinite plate, with no gravity
(Milne-Thomson 1968, Theoretical Hydrodynamics, the chapter on free streamlines; Birkhoff &
Zarantonello 1957, Jets, Wakes, and Cavities). The derivation below is the hodograph method of both.

Steady, inviscid, irrotational flow; the plate is z = 0, the jet comes down the axis x = 0 and splits
into two sheets of thickness b/2 that leave along the plate at speed U (Bernoulli on the free
streamlines, where p = 0). Take the half x > 0. With the complex potential w = phi + i psi and the
flux Q = U b, the half flow is the strip 0 < psi < Q/2: psi = 0 is the axis and then the plate, the
stagnation point is w = 0, psi = Q/2 the free streamline. Its hodograph zeta = (u - i w)/U is the
quarter disc |zeta| < 1 in the first quadrant: the axis is zeta = i y (y = |w|/U from 1 upstream to 0
at the stagnation point), the plate zeta = s (s = q/U from 0 to 1 downstream), the free streamline
|zeta| = 1. Both map onto the upper half plane, the strip by tau = exp(2 pi w/Q) and the quarter disc
by sigma = -(zeta^2 + zeta^-2)/2, and the Moebius map that matches the three corners (upstream,
stagnation point, downstream: tau = 0, 1, infinity to sigma = 1, infinity, -1) is
sigma = (1 + tau)/(1 - tau). On the plate this gives

    exp(2 pi phi/Q) = ((1 + s^2)/(1 - s^2))^2,   phi = (U b/pi) ln((1 + s^2)/(1 - s^2)),

and with d phi = q dx along it, dx/ds = (4 b/pi)/(1 - s^4), so that

    x(s) = (b/pi) [ln((1 + s)/(1 - s)) + 2 arctan s],   p(x)/(rho U^2/2) = 1 - s^2      (0 <= s < 1)

by Bernoulli. Checks of the formula (tests/test_plane_jet.py):

- p(0) = rho U^2/2 (s = 0), the stagnation pressure; p(-x) = p(x) by symmetry;
- the wall force: 2 int_0^1 (rho U^2/2)(1 - s^2) dx/ds ds = (4 rho U^2 b/pi) int_0^1 ds/(1 + s^2)
  = rho U^2 b exactly, the jet's momentum flux (the sheets leave parallel to the plate and carry no
  normal momentum);
- the decay: 1 - s ~ 2 exp(pi/2 - pi x/b) far out, so p falls like exp(-pi |x|/b); the plate within
  |x| < b carries (4/pi) arctan s(b) = 81 % of the force, within |x| < 2 b 98.9 %.

On the axis zeta = i y the same steps give the height h above the plate at which the jet moves at
speed y U: h(y) = (b/pi) [ln((1 + y)/(1 - y)) + 2 arctan y], the plate's law: the pressure on the axis
at height h equals the plate's at distance h from the axis. At h = 2 b the jet moves at 0.983 U and
carries 3.5 % of the stagnation pressure; at 3 b, 0.16 %.

The window of a run (:meth:`PlaneJet.window`): a slug of length L whose front starts a gap g above
the plate, moving at U, strikes it at t0 = g/U. The flow near the plate is taken as the steady jet
from t0 + 3 b/U, when the fluid that lay within 2 b of the plate at the impact (where the impact, not
the steady jet, set its motion) has reached the plate and gone b along it, beyond most of the force,
until t0 + (L - 2 b)/U, when the slug's tail reaches the height 2 b above the plate, below which the
steady jet has slowed by 1.7 % and more. These times come from the geometry alone.

The measurement (:class:`JetRecorder`, :func:`jet_figures`), every step of the run:

- the wall force F(t): the pressure of the wall particles of the plate's top face integrated along it
  (:func:`mpsval.vv.metrics.wall_force`), the force a user designs the plate with; its mean over the
  window is set against rho U^2 b;
- the momentum force: the rate at which the fluid's normal momentum sum m w changes over the window,
  (P(t1) - P(t0))/(t1 - t0): the force the solids exert on the fluid, whatever the method's form of
  that force (pairs with the wall particles or the wall's Neumann condition, collisions, viscosity);
  with no gravity nothing else changes the momentum of a method that conserves it (the pair forms of
  cmps-corrected), so it checks the case (the slug brings rho U^2 b) more than the method: such a
  method meets it whatever its wall pressure, which is why the target is on the wall force;
- the stagnation pressure: the window mean of the gauge on the axis at the plate (the mean-within-radius
  rule of mpsval.method.probes), and beside it the mean of the two face particles nearest the axis;
- the profile: the window mean of each face particle's pressure set against p(x) within |x| <= 2 b,
  the rms of the difference over rho U^2/2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpsval.cases import build
from mpsval.cases.geometry import wall_layers
from mpsval.kernels.constants import KIND_WALL
from mpsval.vv import metrics

#: the start of the quasi-steady window after the impact, in b/U
SETTLING_TIMES = 3.0
#: the height above the plate, in b, that the slug's tail must not pass in the window
UPSTREAM_REACH = 2.0
#: the half-width, in b, of the plate over which the profile is compared (98.9 % of the force)
PROFILE_REACH = 2.0


def wall_distance(speed_ratio) -> np.ndarray:
    """x/b on the plate where the flow moves at speed ``speed_ratio`` U (0 <= s < 1):
    (1/pi) [ln((1 + s)/(1 - s)) + 2 arctan s]."""
    s = np.asarray(speed_ratio, dtype=np.float64)
    if np.any((s < 0.0) | (s >= 1.0)):
        raise ValueError("speed_ratio must lie in 0 <= s < 1")
    return (2.0 * np.arctanh(s) + 2.0 * np.arctan(s)) / math.pi


def _artanh_speed_ratio(distance) -> np.ndarray:
    """u = artanh s on the plate at x/b = ``distance`` (either sign), the inverse of :func:`wall_distance`
    in u, in which x/b = (2/pi)(u + arctan tanh u) has a slope between 2/pi and 4/pi: Newton's method
    from u = pi |x|/(4 b) converges to round-off for every x. (In s the inverse is ill-conditioned
    near s = 1: 1 - s ~ exp(-pi x/b).)"""
    x = np.abs(np.asarray(distance, dtype=np.float64))
    u = 0.25 * math.pi * x
    for _ in range(60):
        s = np.tanh(u)
        residual = 2.0 * (u + np.arctan(s)) / math.pi - x
        slope = 2.0 * (1.0 + (1.0 - s * s) / (1.0 + s * s)) / math.pi
        u = u - residual / slope
        if np.all(np.abs(residual) <= 1e-14 * np.maximum(1.0, x)):
            break
    return u


def wall_speed_ratio(distance) -> np.ndarray:
    """s = q/U on the plate at x/b = ``distance`` (either sign)."""
    return np.tanh(_artanh_speed_ratio(distance))


def wall_pressure_coefficient(distance) -> np.ndarray:
    """p/(rho U^2/2) = 1 - s^2 on the plate at x/b = ``distance``, as 1/cosh^2 u = 4 e^-2u/(1 + e^-2u)^2
    (u = artanh s), which keeps its relative accuracy where s is close to 1 and does not overflow."""
    decay = np.exp(-2.0 * _artanh_speed_ratio(distance))
    return 4.0 * decay / (1.0 + decay) ** 2


@dataclass(frozen=True)
class PlaneJet:
    """The jet of thickness ``width`` b (m) at speed ``speed`` U (m/s) in a fluid of density ``rho``, and
    the run's slug: its front ``gap`` (m) above the plate at t = 0 and its ``length`` L (m)."""

    width: float
    speed: float
    rho: float = 1000.0
    gap: float = 0.0
    length: float = math.inf

    @property
    def momentum_flux(self) -> float:
        """rho U^2 b (N/m): the wall force per unit width."""
        return self.rho * self.speed**2 * self.width

    @property
    def stagnation_pressure(self) -> float:
        """rho U^2/2 (Pa)."""
        return 0.5 * self.rho * self.speed**2

    @property
    def time_scale(self) -> float:
        """b/U (s)."""
        return self.width / self.speed

    @property
    def impact_time(self) -> float:
        """g/U (s): when the slug's front reaches the plate."""
        return self.gap / self.speed

    def wall_pressure(self, x) -> np.ndarray:
        """p (Pa) on the plate at x (m) from the axis."""
        return self.stagnation_pressure * wall_pressure_coefficient(np.asarray(x) / self.width)

    def window(self) -> tuple[float, float]:
        """(t0 + 3 b/U, t0 + (L - 2 b)/U): the quasi-steady window of the module docstring."""
        start = self.impact_time + SETTLING_TIMES * self.time_scale
        end = self.impact_time + (self.length - UPSTREAM_REACH * self.width) / self.speed
        if not end > start:
            raise ValueError(f"the slug (L = {self.length:g} m) is too short for a quasi-steady window: "
                             f"it needs L > {SETTLING_TIMES + UPSTREAM_REACH:g} b = "
                             f"{(SETTLING_TIMES + UPSTREAM_REACH) * self.width:g} m")
        return start, end


def jet_of_case(case) -> PlaneJet:
    """The PlaneJet of a case built like ``plane-jet``: one rectangular fluid block (the slug) moving
    straight down at the initial velocity's offset onto the top z = z1 of the first wall block."""
    slug, plate = case.fluid[0], case.walls[0]
    speed = -case.velocity_offset[1]
    if speed <= 0.0 or case.velocity_offset[0] != 0.0 or any(map(any, case.velocity_gradient)):
        raise ValueError(f"case {case.name!r}: the slug must move straight down at a uniform speed")
    return PlaneJet(width=slug.x1 - slug.x0, speed=speed, rho=case.rho, gap=slug.z0 - plate.z1,
                    length=slug.z1 - slug.z0)


def plate_face(case, pos, kind, dx: float) -> np.ndarray:
    """The wall particles of the plate's top face (the first wall block's z1), ordered in x."""
    plate = case.walls[0]
    return metrics.wall_face(pos, kind == KIND_WALL, 1, plate.z1 - 0.5 * dx, (plate.x0, plate.x1), dx)


class JetRecorder:
    """A progress observer of mpsval.method.simulate.simulate: after every step, the time, the
    pressures of the plate's face particles, the fluid's normal momentum sum m w over the active fluid
    and the number of fluid particles taken out of the flow."""

    @classmethod
    def for_run(cls, case, options, dx: float) -> JetRecorder:
        """The recorder of a run of ``case`` with ``options`` at ``dx``: its face indices those of the
        particles the run builds (in the same order). b/dx must be an even whole number, so that the
        slug's edges x = -b/2 and b/2 lie midway between lattice columns and its particles fill the
        width b, whose momentum flux the figures compare with."""
        width = jet_of_case(case).width
        columns = width / dx
        if abs(columns - round(columns)) > 1e-9 * columns or round(columns) % 2:
            raise ValueError(f"dx = {dx:g} m gives b/dx = {columns:g} for the slug width b = {width:g} m; "
                             "choose dx so that b/dx is an even whole number")
        return cls(case, build(case, dx, wall_layers(options.re_max_over_l0)), dx)

    def __init__(self, case, particles, dx: float):
        self.face = plate_face(case, particles.pos, particles.kind, dx)
        self.face_x = particles.pos[self.face, 0].copy()
        self.mass = case.rho * dx**2
        self.times: list[float] = []
        self.face_pressure: list[np.ndarray] = []
        self.momentum: list[float] = []
        self.inactive: list[int] = []

    def __call__(self, simulation, _stats) -> None:
        part, fluid = simulation.particles, slice(0, simulation.n_fluid)
        active = ~simulation.inactive
        self.times.append(simulation.time)
        self.face_pressure.append(part.p[self.face].copy())
        self.momentum.append(self.mass * float(part.vel[fluid, -1][active].sum()))
        self.inactive.append(int(np.count_nonzero(simulation.inactive)))


def _time_mean(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The trapezoidal time mean of y (over its first axis) on the samples t."""
    return np.trapezoid(y, t, axis=0) / (t[-1] - t[0])


def jet_figures(jet: PlaneJet, record: JetRecorder, stagnation_gauge: np.ndarray, dx: float) -> dict:
    """The figures of a run over the jet's window (the module docstring): ``wall_force`` and
    ``momentum_force`` (N/m) beside ``momentum_flux`` rho U^2 b, ``stagnation_pressure`` (the gauge) and
    ``stagnation_wall`` (Pa) beside ``stagnation_exact`` rho U^2/2, their errors (``..._error``, the
    relative difference), ``wall_force_fluctuation`` (the rms of F(t) about its mean over rho U^2 b),
    ``profile_rms`` and ``left_domain`` (the fluid particles out of the flow at the window's end)."""
    t = np.asarray(record.times)
    start, end = jet.window()
    end_reached = end * (1.0 - 1e-9)  # the clock's last step ends at t_end to round-off
    inside = (t >= start) & (t <= end * (1.0 + 1e-9))
    if t[-1] < end_reached or np.count_nonzero(inside) < 2:
        raise ValueError(f"the run ends at t = {t[-1]:g} s, before the window {start:g}-{end:g} s ends")
    t_in = t[inside]
    face_p = np.asarray(record.face_pressure)[inside]
    force = dx * face_p.sum(axis=1)
    momentum = np.asarray(record.momentum)[inside]
    profile = _time_mean(t_in, face_p)
    near_axis = np.argsort(np.abs(record.face_x))[:2]
    compared = np.abs(record.face_x) <= PROFILE_REACH * jet.width
    wall_force = float(_time_mean(t_in, force))
    figures = {
        "momentum_flux": jet.momentum_flux, "wall_force": wall_force,
        "momentum_force": (momentum[-1] - momentum[0]) / (t_in[-1] - t_in[0]),
        "wall_force_fluctuation": float(np.sqrt(_time_mean(t_in, (force - wall_force) ** 2))) / jet.momentum_flux,
        "stagnation_exact": jet.stagnation_pressure,
        "stagnation_pressure": float(_time_mean(t_in, np.asarray(stagnation_gauge)[inside])),
        "stagnation_wall": float(profile[near_axis].mean()),
        "profile_rms": float(np.sqrt(np.mean((profile[compared] - jet.wall_pressure(record.face_x[compared])) ** 2)))
        / jet.stagnation_pressure,
        "left_domain": int(np.asarray(record.inactive)[inside][-1]),
        "window_start": start, "window_end": end}
    for name, exact in (("wall_force", "momentum_flux"), ("momentum_force", "momentum_flux"),
                        ("stagnation_pressure", "stagnation_exact"), ("stagnation_wall", "stagnation_exact")):
        figures[f"{name}_error"] = figures[name] / figures[exact] - 1.0
    return figures

