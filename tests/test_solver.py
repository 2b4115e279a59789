"""The semi-implicit solver on coarse cases: hydrostatics, momentum, a dam break."""


import numpy as np
import pytest
from stages.stage_cases import STILL_WATER

from mpsval.cases import Case
from mpsval.cases.builtin import builtin_case
from mpsval.cases.geometry import Box, Rectangle
from mpsval.kernels.constants import KIND_FLUID
from mpsval.method.options import PRESETS, method_options
from mpsval.method.simulate import simulate
from mpsval.method.stages import CONCERNS
from mpsval.method.step import Simulation
from mpsval.vv.metrics import hydrostatic_field_error

PRESET_NAMES = sorted(PRESETS)


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_hydrostatic_bottom_pressure(preset):
    case = builtin_case("hydrostatic")  # H = 0.2 m, dx = H/20, 1 s
    result = simulate(case, method=preset, t_end=1.0)
    last = result.times > result.times[-1] - 0.3
    pressure = result.probe("bottom").values[last]
    rho_g_h = case.rho * 9.81 * 0.2
    # issue acceptance: mean within 5 % of rho g H over the last 0.3 s
    assert abs(pressure.mean() / rho_g_h - 1.0) <= 0.05, (preset, pressure.mean() / rho_g_h)


#: the 3-D still box (0.2 x 0.1 m, H = 0.2 m) at H/10: 500 fluid particles, 5116 with the walls and dummies
STILL_BOX_DX, STILL_BOX_STEPS = 0.02, 40
#: the field error's bound over the second half of the first STILL_BOX_STEPS steps (about 40 ms from rest).
#: Measured when the test was written: cmps 0.050, cmps-sbv 0.050, cmps-hs 0.034, mps 0.057, and the 2-D tank
#: at the same H/dx and steps 0.036, 0.036, 0.033, 0.052; the weakly compressible preset 0.122 (2-D 0.200),
#: the start-up oscillation of its compressibility from p = 0. A 3-D run with the vertical or the lattice
#: constants of 2-D is far beyond (no hydrostatic pressure at all is 0.58).
STILL_BOX_FIELD_ERROR = {"cmps-hs-hl-wc-asym-vp-shift": 0.2}
STILL_BOX_FIELD_ERROR_INCOMPRESSIBLE = 0.08


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_the_3d_still_box_builds_the_hydrostatic_pressure(preset):
    case = builtin_case("hydrostatic-3d")
    sim = Simulation(case, method_options(preset), STILL_BOX_DX)
    nf, rho_g, depth = sim.n_fluid, case.rho * 9.81, case.fluid_top()
    assert sim.dim == 3 and nf == 10 * 5 * 10
    errors = []
    for k in range(STILL_BOX_STEPS):
        sim.step()
        if k >= STILL_BOX_STEPS // 2:
            errors.append(hydrostatic_field_error(sim.particles.pos[:nf, 2], sim.particles.p[:nf], case.rho, 9.81, depth))
    error, fluid = float(np.mean(errors)), sim.particles.pos[:nf]
    print(f"{preset}: field error {error:.4f}, bottom gauge {sim.sample_probes()[0][0] / (rho_g * depth):.4f} rho g H")
    assert error <= STILL_BOX_FIELD_ERROR.get(preset, STILL_BOX_FIELD_ERROR_INCOMPRESSIBLE)
    assert ((fluid > 0.0) & (fluid < [0.2, 0.1, 0.4])).all(), "fluid left the tank"


#: the options a variant needs beside it over cmps-hs: to be valid (their validate() refuses it otherwise), and
#: with gravity in the pressure the still-water equilibrium of tests/stages/test_body_force.py
COMPANIONS = {("body_force", "pressure"): STILL_WATER, ("ppe_source", "density"): {"density_error_weight": 0.0}}
VARIANTS = [(concern.option, value) for concern in CONCERNS.values() for value in concern.variants]
#: Eq. 26 as printed sucks where the fluid is compressed (test_printed_hs_source_sucks_where_fluid_is_compressed)
SUCKS = ("ppe_source", "hs")


@pytest.mark.slow
@pytest.mark.parametrize(("option", "value"), VARIANTS, ids=[f"{o}={v}" for o, v in VARIANTS])
def test_every_option_value_steps_the_3d_still_box(option, value):
    # every stage's every variant in 3-D: the fluid stays in the tank and the bed feels the water's weight
    case = builtin_case("hydrostatic-3d")
    sim = Simulation(case, method_options("cmps-hs", {option: value, **COMPANIONS.get((option, value), {})}),
                     STILL_BOX_DX)
    for _ in range(3):
        sim.step()
    nf, part = sim.n_fluid, sim.particles
    assert ((part.pos[:nf] > 0.0) & (part.pos[:nf] < [0.2, 0.1, 0.4])).all()
    bed = np.mean(part.p[:nf][part.pos[:nf, 2] < STILL_BOX_DX]) / (case.rho * 9.81 * case.fluid_top())
    print(f"{option} = {value}: bed pressure {bed:.3f} rho g H")
    assert bed == 0.0 if (option, value) == SUCKS else bed > 0.5


def test_printed_hs_source_sucks_where_fluid_is_compressed():
    """V&V finding: Eq. 26 as printed has the opposite sign of Eq. 10 for the same compression."""
    case = builtin_case("hydrostatic")
    bottom = {}
    for source in ("hs", "hs-corrected"):
        # first step from rest: gravity moves the fluid towards the bottom wall
        sim = Simulation(case, method_options("cmps", {"ppe_source": source, "clip_negative_pressure": False}),
                         case.dx)
        sim.step()
        bottom[source] = sim.sample_probes()[0][0]
    assert bottom["hs"] < 0.0 < bottom["hs-corrected"]
    assert bottom["hs"] == pytest.approx(-bottom["hs-corrected"], rel=1e-9)


def rotating_patch(dim, omega=2.0):
    """A free square (2-D, side 0.2 m) or cube (3-D, side 0.1 m) of fluid in solid rotation u = w x (r - c), no
    gravity; in 3-D about an axis along no lattice direction, so that every component moves."""
    side = 0.2 if dim == 2 else 0.1
    centre = np.full(dim, side / 2)
    if dim == 2:
        spin = np.array([[0.0, -omega], [omega, 0.0]])
        shape = Rectangle(0.0, 0.0, side, side)
    else:
        wx, wy, wz = omega * np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
        spin = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
        shape = Box(0.0, 0.0, 0.0, side, side, side)
    return Case(name="rotating-patch", description="free patch in solid rotation, no gravity",
                fluid=(shape,), dx=0.01, t_end=1.0, gravity=(0.0,) * dim,
                velocity_gradient=tuple(map(tuple, spin)), velocity_offset=tuple(-spin @ centre),
                domain=(-1.0,) * dim + (1.2,) * dim)


def angular_momentum(pos, vel):
    """sum r x u: the scalar of the x-z plane in 2-D, the vector in 3-D."""
    if pos.shape[1] == 2:
        return np.array([np.sum(pos[:, 0] * vel[:, 1] - pos[:, 1] * vel[:, 0])])
    return np.cross(pos, vel).sum(axis=0)


def momentum_drift(gradient, dim=2):
    sim = Simulation(rotating_patch(dim), method_options("cmps", {"gradient": gradient}), 0.01)
    part = sim.particles
    # break the mirror symmetries of the lattice, which would cancel the errors of Eq. 4 too
    part.pos += np.random.default_rng(5).uniform(-0.1, 0.1, part.pos.shape) * 0.01
    scale_linear = np.abs(part.vel).sum()
    scale_angular = np.sum(np.linalg.norm(part.pos, axis=1) * np.linalg.norm(part.vel, axis=1))
    linear0, angular0 = part.vel.sum(axis=0), angular_momentum(part.pos, part.vel)
    for _ in range(200 if dim == 2 else 60):
        sim.step()
    return (np.abs(part.vel.sum(axis=0) - linear0).max() / scale_linear,
            np.abs(angular_momentum(part.pos, part.vel) - angular0).max() / scale_angular)


@pytest.mark.parametrize("dim", [2, 3])
def test_cmps_conserves_linear_momentum_of_a_free_patch(dim):
    linear, angular = momentum_drift("cmps-corrected", dim)
    # pair forces are antisymmetric: the sum cancels to round-off over 200 steps (60 in 3-D)
    assert linear <= 1e-10, linear
    print(f"{dim}-D cmps-corrected: linear {linear:.2e}, angular {angular:.2e}")


@pytest.mark.parametrize("dim", [2, 3])
def test_standard_gradient_does_not_conserve_momentum(dim):
    linear, angular = momentum_drift("standard", dim)
    print(f"{dim}-D standard: linear {linear:.2e}, angular {angular:.2e}")
    assert linear > 1e-8, "negative control: Eq. 4 pair forces are not antisymmetric"


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_dam_break_runs_and_keeps_its_fluid(preset):
    case = builtin_case("dam-break-lobovsky")
    result = simulate(case, method=preset, dx=0.01, t_end=0.3)  # raises on NaN or escape
    fluid = result.kind == KIND_FLUID
    last = result.snapshots[-1]
    assert last.time == pytest.approx(0.3, abs=2e-3)
    # the 0.6 m x 0.3 m column at 10 mm spacing holds 60 x 30 particles, and keeps them
    assert np.count_nonzero(fluid) == 60 * 30 == np.count_nonzero(np.isfinite(last.pos[fluid]).all(axis=1))
    inside = ((last.pos[fluid, 0] > -0.5 * 0.01) & (last.pos[fluid, 0] < 1.61 + 0.5 * 0.01)
              & (last.pos[fluid, 1] > -0.5 * 0.01))
    assert inside.all(), f"{np.count_nonzero(~inside)} fluid particles went through a wall"
    assert np.isfinite(result.pressure).all()
    # the surge front has left the column (Martin & Moyce 1952: about 2 sqrt(g H) after release)
    assert last.pos[fluid, 0].max() > 0.9


def test_state_has_no_side_effect_and_a_restart_reuses_the_hierarchy_bitwise():
    # the bug this catches: state() resetting the AMG hierarchy (the trajectory then depends on
    # how often checkpoints are written), or restore() not rebuilding the saved hierarchy
    case = builtin_case("dam-break-lobovsky")
    options = method_options("cmps-hs", {"ppe_solver": "amg"})
    untouched = Simulation(case, options, 0.02)
    first = Simulation(case, options, 0.02)
    for _ in range(8):
        untouched.step()
        first.step()
        first.state()
    saved = first.state()
    assert first.hierarchy.setups == untouched.hierarchy.setups == 1
    for _ in range(8):
        untouched.step()
        first.step()
    second = Simulation(case, options, 0.02)
    second.restore(saved)
    for _ in range(8):
        second.step()
    for name in ("pos", "vel", "p"):
        np.testing.assert_array_equal(getattr(first.particles, name), getattr(untouched.particles, name))
        np.testing.assert_array_equal(getattr(second.particles, name), getattr(first.particles, name))
