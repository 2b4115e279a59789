"""The plane jet striking a wall: its exact answer (mpsval.vv.plane_jet), its built-in case, the wall-force
measure on the still tank, and a coarse run."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from mpsval.cases import build
from mpsval.cases.builtin import builtin_case, builtin_folder
from mpsval.cases.geometry import wall_layers
from mpsval.kernels.constants import KIND_FLUID, KIND_WALL
from mpsval.method.options import method_options
from mpsval.method.simulate import simulate
from mpsval.vv import metrics
from mpsval.vv.plane_jet import JetRecorder, PlaneJet, jet_figures, jet_of_case, wall_distance, wall_pressure_coefficient, wall_speed_ratio

JET = PlaneJet(width=0.1, speed=2.0, rho=1000.0)


# --- the exact answer -------------------------------------------------------------------------------

def test_wall_pressure_integrates_to_the_momentum_flux():
    # the sheets leave parallel to the plate: the force is rho U^2 b exactly, over x and over s
    over_x, _ = quad(JET.wall_pressure, -math.inf, math.inf, epsabs=0.0, epsrel=1e-12, limit=200)
    assert over_x == pytest.approx(JET.momentum_flux, rel=1e-9)
    # p dx = (rho U^2/2)(1 - s^2) dx/ds ds, dx/ds from the closed form x(s) by differences
    h = 1e-6
    slope = lambda s: JET.width * (wall_distance(min(s + h, 1 - 1e-15)) - wall_distance(max(s - h, 0.0))) / (  # noqa: E731
        min(s + h, 1 - 1e-15) - max(s - h, 0.0))
    over_s, _ = quad(lambda s: 2 * JET.stagnation_pressure * (1 - s * s) * slope(s), 0.0, 1.0 - 1e-9, limit=200)
    assert over_s == pytest.approx(JET.momentum_flux, rel=1e-6)


def test_stagnation_pressure_symmetry_and_decay():
    assert JET.wall_pressure(0.0) == pytest.approx(0.5 * 1000.0 * 2.0**2, rel=1e-15)
    x = np.linspace(-0.5, 0.5, 101)
    assert np.array_equal(JET.wall_pressure(x), JET.wall_pressure(-x))
    half = wall_pressure_coefficient(np.linspace(0.0, 6.0, 601))
    assert np.all(np.diff(half) < 0.0) and half[-1] > 0.0
    # near the axis x = (4 b/pi)(s + s^5/5 + ...): 1 - s^2 = 1 - (pi x/4b)^2 to fourth order
    assert wall_pressure_coefficient(1e-3) == pytest.approx(1 - (math.pi * 1e-3 / 4) ** 2, abs=1e-11)
    # far out 1 - s ~ 2 exp(pi/2 - pi x/b): one b further on, p falls by exp(-pi)
    assert wall_pressure_coefficient(6.0) / wall_pressure_coefficient(5.0) == pytest.approx(math.exp(-math.pi),
                                                                                              rel=1e-5)


def test_speed_ratio_inverts_the_distance():
    s = np.array([0.0, 1e-8, 0.3, 0.734, 0.99, 1 - 1e-10])
    assert np.allclose(wall_speed_ratio(wall_distance(s)), s, rtol=0.0, atol=1e-13)
    assert np.allclose(wall_distance(wall_speed_ratio(np.array([0.0, 0.5, 2.0, 4.0]))), [0.0, 0.5, 2.0, 4.0],
                       rtol=1e-10, atol=0.0)
    with pytest.raises(ValueError, match="0 <= s < 1"):
        wall_distance(1.0)


def test_window_is_that_of_the_geometry():
    jet = PlaneJet(width=0.1, speed=1.0, gap=0.05, length=1.0)
    assert jet.window() == pytest.approx((0.05 + 0.3, 0.05 + 0.8))
    with pytest.raises(ValueError, match="too short"):
        PlaneJet(width=0.1, speed=1.0, length=0.5).window()


# --- the case ---------------------------------------------------------------------------------------

def test_case_slug_brings_the_momentum_flux_of_theory():
    case = builtin_case("plane-jet")
    assert (builtin_folder("plane-jet") / "README.md").is_file()
    jet = jet_of_case(case)
    assert (jet.width, jet.speed, jet.gap, jet.length) == pytest.approx((0.1, 1.0, 0.05, 1.0))
    assert case.gravity == (0.0, 0.0) and case.t_end == pytest.approx(jet.window()[1])
    particles = build(case, case.dx, layers=3)
    fluid = particles.kind == KIND_FLUID
    # the momentum flux through a plane across the slug: sum m w^2 over the slug's length
    flux = case.rho * case.dx**2 * float((particles.vel[fluid, 1] ** 2).sum()) / jet.length
    assert flux == pytest.approx(jet.momentum_flux, rel=1e-12)
    gauge = case.gauges[0].position
    assert gauge == (0.0, case.walls[0].z1)
    with pytest.raises(ValueError, match="even whole number"):
        JetRecorder.for_run(case, method_options("cmps-hs"), jet.width / 15)


# --- the wall-force measure ---------------------------------------------------------------------------

def tank_faces(case, pos, kind, dx):
    wall, height, width = kind == KIND_WALL, case.tank.height, case.tank.width
    return (metrics.wall_face(pos, wall, 0, -0.5 * dx, (0.0, height), dx),
            metrics.wall_face(pos, wall, 0, width + 0.5 * dx, (0.0, height), dx))


def test_wall_force_of_a_hydrostatic_pressure_is_rho_g_h2_over_2():
    case = builtin_case("hydrostatic")
    depth, g, dx = 0.2, 9.81, 0.01
    particles = build(case, dx, layers=3)
    p = np.maximum(case.rho * g * (depth - particles.pos[:, 1]), 0.0)
    for face in tank_faces(case, particles.pos, particles.kind, dx):
        assert len(face) == round(case.tank.height / dx)
        assert np.all(np.diff(particles.pos[face, 1]) > 0.0)
        assert metrics.wall_force(p[face], dx) == pytest.approx(case.rho * g * depth**2 / 2, rel=1e-12)


def test_wall_force_on_the_still_tank():
    # the new preset holds the tank's pressure targets; at H/20 over 0.25-0.5 s (every step) its
    # side-wall forces were measured 0.963 and 1.003 of rho g H^2/2, their mean 0.983 (the sloshing
    # that the start leaves raises one wall's force as it lowers the other's)
    case, preset, dx = builtin_case("hydrostatic"), "cmps-hs-hl-wc-asym-vp-shift", 0.01
    particles = build(case, dx, wall_layers(method_options(preset).re_max_over_l0))  # the run's own order
    faces = tank_faces(case, particles.pos, particles.kind, dx)
    forces = []

    def record(simulation, _stats):
        if simulation.time >= 0.25:
            forces.append([metrics.wall_force(simulation.particles.p[face], dx) for face in faces])

    simulate(case, preset, dx=dx, t_end=0.5, progress=record)
    mean = np.mean(forces, axis=0) / (case.rho * 9.81 * 0.2**2 / 2)
    assert mean == pytest.approx([1.0, 1.0], abs=0.05)
    assert mean.mean() == pytest.approx(1.0, abs=0.03)


# --- a coarse run -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def coarse_jet():
    case = builtin_case("plane-jet")
    dx = 0.01  # b/10
    options = method_options("cmps-hs")
    jet, recorder = jet_of_case(case), JetRecorder.for_run(case, options, dx)
    result = simulate(case, options, dx=dx, t_end=jet.window()[1], progress=recorder)
    return jet_figures(jet, recorder, result.probe("stagnation").values, dx)


def test_coarse_jet_loses_the_slugs_momentum_at_the_momentum_flux(coarse_jet):
    # cmps-corrected pairs conserve momentum, so over the window the fluid's normal momentum changes
    # at the rate the slug feeds the plate: measured 2.0 % above rho U^2 b at b/10 with cmps-hs
    assert abs(coarse_jet["momentum_force_error"]) < 0.05
    # its wall force: measured 14 % high, stagnation pressure 8 % low at b/10; the bounds hold the
    # measure to its scale (a missing spacing, a wrong row or a wrong window is off by far more)
    assert abs(coarse_jet["wall_force_error"]) < 0.25
    assert abs(coarse_jet["stagnation_pressure_error"]) < 0.2
    assert coarse_jet["profile_rms"] < 0.2
