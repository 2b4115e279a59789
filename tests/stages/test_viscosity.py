"""The viscous term of the prediction (mpsval.method.stages.viscosity): each variant calls the operator
of its equation, checked against the NumPy twins, and the step adds nu times it to u*."""

import numpy as np
import pytest
from stage_cases import L0, free_block_simulation
from test_kernels import assert_close

from mpsval.kernels import twins as ref


@pytest.mark.parametrize("viscosity", ["laplacian", "sbv", "sbv-normalised"])
def test_each_variant_is_its_equation(viscosity):
    # catches: a variant wired to another variant's kernel (the three differ on a sheared velocity:
    # the printed Eq. 18 has the opposite sign of the normalised one and another scale), a missing
    # nu, and the Laplacian's lattice constants taken at re_n instead of re_lap. Tolerance: the
    # twins' sums in another order (assert_close, relative 1e-12 of the largest value).
    sim = free_block_simulation(viscosity=viscosity)
    part, lattice = sim.particles, sim.lattice
    rng = np.random.default_rng(5)
    vel = np.ascontiguousarray(np.stack([part.pos[:, 1] ** 2 / L0, rng.normal(size=part.n) * 0.01], axis=1))
    nbrs = ref.neighbours(part.pos, lattice.re_lap)
    nu = sim.case.nu
    expected = {
        "laplacian": lambda: nu * ref.laplacian(part.pos, vel, nbrs, lattice.re_lap, lattice.n0_lap, lattice.lam),
        "sbv": lambda: ref.viscous_sbv(part.pos, vel, nbrs, lattice.re_lap, lattice.n0_lap, nu),
        "sbv-normalised": lambda: ref.viscous_sbv_normalised(part.pos, vel, nbrs, lattice.re_lap,
                                                             lattice.inverse_distance_sum_lap, nu),
    }[viscosity]()
    lists, _ = sim.cache.get(part.pos)
    term = sim.stages.viscosity.term(part.pos, vel, lists.wide)
    assert np.abs(expected).max() > 0.0
    assert_close(term, expected)


def test_the_prediction_adds_dt_times_g_plus_the_viscous_term():
    # catches: a prediction that drops the viscous term or uses the velocity after the collision
    # model. One step of the free block (no gravity) from a sheared velocity: u* = u + dt nu lap u,
    # and r* = r + dt u*, at the start positions.
    sim = free_block_simulation(viscosity="laplacian", collision=False)
    part = sim.particles
    part.vel[:, 0] = part.pos[:, 1] ** 2 / L0
    lists, _ = sim.cache.get(part.pos)
    dt = sim.time_step()
    expected_vel = part.vel + dt * sim.stages.viscosity.term(part.pos, part.vel, lists.wide)
    pos_star, vel_star = sim.predict(lists, dt, dt)
    assert np.abs(expected_vel - part.vel).max() > 0.0
    np.testing.assert_array_equal(vel_star, expected_vel)
    np.testing.assert_array_equal(pos_star, part.pos + dt * expected_vel)
