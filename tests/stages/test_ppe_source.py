"""The error-compensating source (ECS) of Khayyer & Gotoh (2011, J. Comput. Phys. 230) (mpsval.method.stages.ppe_source):
the kernel against its twin, its coefficients vanishing at rest, the signs derived in
mpsval.kernels.compiled.error_compensating_source on states whose answer is known, the option and
its place in the step."""

import math

import numpy as np
import pytest
from test_kernels import assert_close

from mpsval.cases.builtin import builtin_case
from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import KIND_DUMMY
from mpsval.method import step as step_module
from mpsval.method.options import MethodOptions, OptionError, method_options
from mpsval.method.stages.ppe_source import HIGHER_ORDER_SOURCES
from mpsval.method.step import Simulation

L0 = 0.01
RHO, DT = 1000.0, 1.0e-3
#: relative rounding of the ECS: a handful of products and one sum of doubles
ROUNDING = 1e-14


def lattice(scale: float, side: int = 12) -> np.ndarray:
    """A side x side square lattice of spacing scale * L0 (scale < 1: uniformly compressed)."""
    x, z = np.meshgrid(np.arange(side) * L0 * scale, np.arange(side) * L0 * scale, indexing="ij")
    return np.ascontiguousarray(np.stack([x.ravel(), z.ravel()], axis=1))


def lattice_state(scale: float, strain_rate: float, side: int = 12):
    """n and the normalised Dn/Dt (re = 2.1 L0) of a lattice scaled by ``scale`` in the velocity
    u = strain_rate (r - c) (strain_rate < 0 compresses it), and the mask of the particles three
    spacings or more from every edge (full support within 2.1 spacings)."""
    pos = lattice(scale, side)
    vel = np.ascontiguousarray(strain_rate * (pos - pos.mean(axis=0)))
    re = 2.1 * L0
    nbrs = fk.neighbours(pos, re)
    n0, _ = fk.reference_lattice(2, 2.1, L0)
    nd = fk.number_density(pos, nbrs, re)
    rate = fk.number_density_rate_normalised(pos, vel, nbrs, re, n0, fk.lattice_inverse_distance_sum(2, 2.1, L0))
    column, row = np.round(pos.T / (scale * L0)).astype(int)
    interior = (column >= 3) & (column <= side - 4) & (row >= 3) & (row <= side - 4)
    return nd, rate, n0, interior


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_kernel_matches_its_twin(cloud, sign):
    re = 2.1
    nbrs = fk.neighbours(cloud["pos"], re)
    n0, _ = fk.reference_lattice(cloud["dim"], re)
    nd = fk.number_density(cloud["pos"], nbrs, re)
    rate = fk.number_density_rate(cloud["pos"], cloud["u"], nbrs, re)
    args = (nd, rate, n0, RHO, DT, sign)
    assert_close(fk.error_compensating_source(*args), ref.error_compensating_source(*args))


def test_both_coefficients_vanish_at_rest():
    # catches: a coefficient that does not vanish with the state (a constant weight, or alpha and
    # beta swapped onto the wrong factors). At rest (u = 0, so Dn/Dt = 0) a compressed lattice and
    # its surface particles (n far from n0) get exactly 0; so does n = n0 exactly with any rate.
    nd, rate, n0, _ = lattice_state(scale=0.95, strain_rate=0.0)
    assert np.all(rate == 0.0) and np.ptp(nd) > 0.1 * n0
    assert np.all(fk.error_compensating_source(nd, rate, n0, RHO, DT, -1.0) == 0.0)
    rates = np.linspace(-50.0, 50.0, 11)
    assert np.all(fk.error_compensating_source(np.full(11, n0), rates, n0, RHO, DT, -1.0) == 0.0)


@pytest.mark.parametrize("scale, strain_rate", [(0.98, -1.0), (1.02, 1.0)], ids=["compressed", "dilated"])
def test_signs_restore_a_state_moving_away_from_n0(scale, strain_rate):
    # catches: a sign error in either term, a missing factor 2 (one term dropped), a wrong scale
    # (dt or n0 misplaced). A lattice compressed by 2 % and still being compressed (or dilated and
    # still dilating) has e = (n - n0)/n0 and Dn/Dt of one sign. Derived in the kernel's docstring:
    # with the sign s = -1 of hs-corrected / hs-normalised the ECS is then 2 beta times the Eq. 10
    # density term rho/dt^2 (n0 - n)/n0, beta = |dt Dn/Dt / n0|: negative (positive pressure) where
    # compressed, positive where dilated, and the printed sign s = +1 gives exactly its negative.
    nd, rate, n0, interior = lattice_state(scale, strain_rate)
    deviation = (nd - n0) / n0
    assert np.all(np.sign(deviation[interior]) == np.sign(rate[interior]))
    assert np.all(np.abs(deviation[interior]) > 0.01)
    ecs = fk.error_compensating_source(nd, rate, n0, RHO, DT, -1.0)[interior]
    beta = DT * np.abs(rate[interior]) / n0
    expected = 2.0 * beta * fk.ppe_source_density(nd, n0, RHO, DT)[interior]
    assert np.all(np.sign(ecs) == (-1.0 if scale < 1.0 else 1.0))
    np.testing.assert_allclose(ecs, expected, rtol=ROUNDING)
    printed = fk.error_compensating_source(nd, rate, n0, RHO, DT, 1.0)[interior]
    np.testing.assert_array_equal(printed, -ecs)


@pytest.mark.parametrize("scale, strain_rate", [(0.98, 1.0), (1.02, -1.0)], ids=["compressed", "dilated"])
def test_no_compensation_while_the_state_returns_to_n0(scale, strain_rate):
    # catches: an absolute value on the wrong factor (|e| |Dn/Dt| or e Dn/Dt would not cancel). A
    # compressed lattice that expands (or a dilated one that contracts) is already on its way back
    # to n0: the two terms |e| Dn/Dt and |Dn/Dt| e are equal and opposite, exactly.
    nd, rate, n0, interior = lattice_state(scale, strain_rate)
    assert np.all(np.sign((nd - n0)[interior]) == -np.sign(rate[interior]))
    assert np.all(fk.error_compensating_source(nd, rate, n0, RHO, DT, -1.0)[interior] == 0.0)


def test_kernel_refuses_a_sign_that_is_not_one():
    with pytest.raises(ValueError, match="sign must be"):
        fk.error_compensating_source(np.ones(3), np.zeros(3), 1.0, RHO, DT, 0.5)


def test_option_values_and_combinations():
    assert MethodOptions().error_compensation == "none"
    for source in HIGHER_ORDER_SOURCES:
        assert MethodOptions(ppe_source=source, error_compensation="ecs").error_compensation == "ecs"
    # the ECS and a fixed density-error weight may be combined (their terms add)
    assert method_options("cmps-hs", {"error_compensation": "ecs"}).density_error_weight == 0.2
    with pytest.raises(OptionError, match=r"error_compensation = 'ecs' .* ppe_source = 'density' it is not allowed"):
        method_options("cmps", {"error_compensation": "ecs"})
    with pytest.raises(OptionError, match="error_compensation = 'dynamic' is not allowed; choose one of none, ecs"):
        MethodOptions(error_compensation="dynamic")


def compressed_tank(error_compensation: str) -> Simulation:
    """The built-in tank at dx = H/10 with its fluid squeezed to 98 % of its height and still
    being squeezed, u = (0, -z) s^-1: n > n0 and Dn/Dt > 0 inside, the state the ECS acts on."""
    case = builtin_case("hydrostatic")
    sim = Simulation(case, method_options("cmps-hs", {"error_compensation": error_compensation}), 2.0 * case.dx)
    nf = sim.n_fluid
    sim.particles.pos[:nf, 1] *= 0.98
    sim.particles.vel[:nf, 1] = -sim.particles.pos[:nf, 1]
    return sim


def test_the_step_adds_the_ecs_of_the_state_at_its_start(monkeypatch):
    # catches: a step that ignores error_compensation, evaluates the ECS at the predicted state
    # (r*, u*) instead of the start of the step, uses another Dn/Dt than the source's
    # (hs-normalised here), or adds it with the wrong sign. The right-hand sides handed to the PPE
    # solver by two steps from the same state, with and without ECS, must differ by exactly the
    # twin's ECS of the start state on the PPE's unknowns (the roles depend on n* only, which the
    # ECS does not change). Tolerance: rounding of right-hand sides of size max|rhs|.
    captured = {}
    solve = step_module.ppe.solve

    def recording_solve(matrix, rhs, *args, **kwargs):
        captured[label] = rhs.copy()
        return solve(matrix, rhs, *args, **kwargs)

    monkeypatch.setattr(step_module.ppe, "solve", recording_solve)
    unknown = {}
    for label in ("none", "ecs"):
        sim = compressed_tank(label)
        pos, vel = sim.particles.pos.copy(), sim.particles.vel.copy()
        dt = sim.step().dt
        unknown[label] = (sim.particles.kind != KIND_DUMMY) & ~sim.free_surface
    np.testing.assert_array_equal(unknown["ecs"], unknown["none"])
    nbrs = ref.neighbours(pos, sim.lattice.re_n)
    rate = ref.number_density_rate_normalised(pos, vel, nbrs, sim.lattice.re_n, sim.lattice.n0_n, sim.lattice.inverse_distance_sum_n)
    nd = ref.number_density(pos, nbrs, sim.lattice.re_n)
    expected = ref.error_compensating_source(nd, rate, sim.lattice.n0_n, sim.case.rho, dt, -1.0)[unknown["ecs"]]
    scale = np.abs(captured["none"]).max()
    assert np.abs(expected).max() > 1e-3 * scale  # the ECS is not negligible in this state
    assert np.count_nonzero(expected < 0.0) > 0.5 * expected.size  # compressed and compressing: restoring
    assert np.abs(captured["ecs"] - captured["none"] - expected).max() <= 1e-12 * scale


def test_hydrostatic_tank_with_ecs_stays_hydrostatic():
    # catches: an ECS whose scale makes still water blow up or leave rho g (H - z) within a few
    # dozen steps (a misplaced 1/dt, a rate in the wrong units). Near rest the ECS is of second
    # order in the deviations, so this run does not see its sign (the tests above do).
    # hs-normalised + ECS (and the preset's density-error weight) on the built-in tank at
    # dx = H/10 for 0.05 s from rest: every fluid particle's pressure against rho g (H - z), RMS
    # within rho g dx (the Dirichlet condition sits at the surface particles' centres, which are
    # known to one spacing; test_dynamics), and no particle below the top row flagged free surface.
    case = builtin_case("hydrostatic")  # H = 0.2 m
    dx, depth = 2.0 * case.dx, 0.2
    sim = Simulation(case, method_options("cmps-hs", {"error_compensation": "ecs"}), dx)
    nf = sim.n_fluid
    columns = round(0.2 / dx)
    while not sim.finished(0.05):
        stats = sim.step()
    z = sim.particles.pos[:nf, 1]
    error = (sim.particles.p[:nf] - case.rho * 9.81 * (depth - z)) / (case.rho * 9.81 * depth)
    rms = math.sqrt(float(np.mean(error**2)))
    assert rms <= dx / depth, rms
    assert stats.n_free_surface == columns
    assert np.all(sim.free_surface[:nf] <= (z > depth - dx))
