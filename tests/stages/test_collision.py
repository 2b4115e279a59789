"""The collision model as a stage (mpsval.method.stages.collision): the kernel's velocity change on the
fluid rows, the position moved with it, nothing without the model."""

import numpy as np
from stage_cases import L0, free_block_simulation

from mpsval.kernels import twins as ref


def approaching_pair_simulation(collision: bool):
    """The free block with two neighbours of its middle row 0.5 l0 apart, closing at 1 m/s."""
    sim = free_block_simulation(collision=collision)
    part = sim.particles
    left = int(np.argmin(np.abs(part.pos[:, 0] - 8 * L0) + np.abs(part.pos[:, 1] - 5 * L0)))
    right = int(np.argmin(np.abs(part.pos[:, 0] - 9 * L0) + np.abs(part.pos[:, 1] - 5 * L0)))
    part.pos[right, 0] = part.pos[left, 0] + 0.5 * L0
    part.vel[left, 0], part.vel[right, 0] = 0.5, -0.5
    return sim, left, right


def test_the_model_exchanges_momentum_and_moves_the_pair():
    # catches: a stage that drops the position update, applies the change to the solids, or uses
    # another distance than collision_distance_over_l0 l0. The change must be the twin's, with the
    # position moved by dt times it; momentum is conserved by the pair exchange.
    sim, left, _ = approaching_pair_simulation(True)
    part, options, dt = sim.particles, sim.options, 1e-4
    pos, vel = part.pos.copy(), part.vel.copy()
    lists, _ = sim.cache.get(pos)
    change = ref.collision(pos, vel, part.kind, ref.neighbours(pos, sim.lattice.re_n),
                           options.collision_distance_over_l0 * L0, options.restitution)
    assert np.abs(change[left, 0]) > 0.1
    sim.stages.collision.collide(pos, vel, part.kind, lists.near, dt, sim.n_fluid)
    np.testing.assert_allclose(vel, part.vel + change, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(pos, part.pos + dt * change, rtol=0.0, atol=1e-12 * L0)
    assert abs(vel[:, 0].sum() - part.vel[:, 0].sum()) <= 1e-12


def test_without_the_model_nothing_changes():
    sim, _, _ = approaching_pair_simulation(False)
    part = sim.particles
    pos, vel = part.pos.copy(), part.vel.copy()
    lists, _ = sim.cache.get(pos)
    sim.stages.collision.collide(pos, vel, part.kind, lists.near, 1e-4, sim.n_fluid)
    np.testing.assert_array_equal(pos, part.pos)
    np.testing.assert_array_equal(vel, part.vel)
