"""The collision-model kernel against its NumPy twin."""

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import KIND_FLUID


def test_collision_matches_twin(cloud):
    pos, kind = cloud["pos"], cloud["kind"]
    nbrs = fk.neighbours(pos, 1.0)
    args = (pos, cloud["u"], kind, nbrs, 0.9, 0.2)
    du = fk.collision(*args)
    du_ref = ref.collision(*args)
    assert np.abs(du_ref).max() > 0.0, "some pairs must collide"
    assert np.abs(du - du_ref).max() <= 1e-12 * np.abs(du_ref).max()
    assert np.all(du[kind != KIND_FLUID] == 0.0), "only fluid particles move"


def test_head_on_pair_keeps_momentum_and_loses_energy():
    pos = np.array([[0.0, 0.0], [0.4, 0.0]])
    u = np.array([[1.0, 0.0], [-1.0, 0.0]])
    nbrs = fk.neighbours(pos, 1.0)
    du = fk.collision(pos, u, np.zeros(2, dtype=np.int64), nbrs, 0.5, 0.2)
    after = u + du
    np.testing.assert_allclose(after.sum(axis=0), [0.0, 0.0], atol=1e-15)
    # restitution 0.2: the approach speed 2 becomes a separation speed 0.4
    assert abs((after[1, 0] - after[0, 0]) - 0.4) < 1e-15
