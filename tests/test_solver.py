"""The semi-implicit solver on coarse cases: hydrostatics, momentum, a dam break."""


import numpy as np
import pytest

from mpsval.cases import Case
from mpsval.cases.builtin import builtin_case
from mpsval.cases.geometry import Rectangle
from mpsval.kernels.constants import KIND_FLUID
from mpsval.method.options import PRESETS, method_options
from mpsval.method.simulate import simulate
from mpsval.method.step import Simulation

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


def rotating_patch(omega=2.0):
    side, centre = 0.2, 0.1
    return Case(name="rotating-patch", description="free square patch in solid rotation, no gravity",
                fluid=(Rectangle(0.0, 0.0, side, side),), dx=0.01, t_end=1.0, gravity=(0.0, 0.0),
                velocity_gradient=((0.0, -omega), (omega, 0.0)), velocity_offset=(omega * centre, -omega * centre),
                domain=(-1.0, -1.0, 1.2, 1.2))


def momentum_drift(gradient):
    sim = Simulation(rotating_patch(), method_options("cmps", {"gradient": gradient}), 0.01)
    part = sim.particles
    # break the mirror symmetries of the lattice, which would cancel the errors of Eq. 4 too
    part.pos += np.random.default_rng(5).uniform(-0.1, 0.1, part.pos.shape) * 0.01
    scale_linear = np.abs(part.vel).sum()
    def angular():
        return np.sum(part.pos[:, 0] * part.vel[:, 1] - part.pos[:, 1] * part.vel[:, 0])
    scale_angular = np.sum(np.linalg.norm(part.pos, axis=1) * np.linalg.norm(part.vel, axis=1))
    linear0, angular0 = part.vel.sum(axis=0), angular()
    for _ in range(200):
        sim.step()
    return (np.abs(part.vel.sum(axis=0) - linear0).max() / scale_linear,
            abs(angular() - angular0) / scale_angular)


def test_cmps_conserves_linear_momentum_of_a_free_patch():
    linear, angular = momentum_drift("cmps-corrected")
    # pair forces are antisymmetric: the sum cancels to round-off over 200 steps
    assert linear <= 1e-10, linear
    print(f"cmps-corrected: linear {linear:.2e}, angular {angular:.2e}")


def test_standard_gradient_does_not_conserve_momentum():
    linear, angular = momentum_drift("standard")
    print(f"standard: linear {linear:.2e}, angular {angular:.2e}")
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
