"""Neighbour lists from the cell-linked list against a brute-force search."""

import numpy as np
import pytest
from conftest import perturbed_lattice

from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref


def brute_force(pos, radius):
    """Every j != i with |r_j - r_i|^2 <= radius^2, the squared distance summed per axis."""
    diff = pos[None, :, :] - pos[:, None, :]
    d2 = np.zeros(diff.shape[:2])
    for a in range(pos.shape[1]):
        d2 = d2 + diff[:, :, a] ** 2
    inside = d2 <= radius * radius
    np.fill_diagonal(inside, False)
    return [np.flatnonzero(row) for row in inside]


def as_rows(nbrs):
    return [nbrs.indices[nbrs.offsets[i]:nbrs.offsets[i + 1]] for i in range(nbrs.n)]


def assert_same_lists(nbrs, expected):
    rows = as_rows(nbrs)
    assert len(rows) == len(expected)
    for i, (row, want) in enumerate(zip(rows, expected, strict=False)):
        np.testing.assert_array_equal(row, want, err_msg=f"row {i}")


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("radius", [0.9, 2.1, 3.1, 4.0])
def test_random_lattice_matches_brute_force(dim, radius):
    pos = perturbed_lattice(dim, 16 if dim == 2 else 7, 0.25, seed=3)
    nbrs = fk.neighbours(pos, radius)
    assert_same_lists(nbrs, brute_force(pos, radius))
    assert_same_lists(ref.neighbours(pos, radius), brute_force(pos, radius))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("slack", [3, 0, -2], ids=["room to spare", "room exact", "rows outgrow their room"])
def test_a_search_into_room_per_row_matches_brute_force(dim, slack):
    # the one-pass search writes each row into the room it is given and closes the rows up; where
    # some row is longer than its room it falls back on the fill pass. Either way: the list of a
    # search without room
    pos = perturbed_lattice(dim, 16 if dim == 2 else 7, 0.25, seed=3)
    expected = brute_force(pos, 2.1)
    room = np.maximum(np.array([len(row) for row in expected]) + slack, 0)
    if slack < 0:
        room[::2] += 5  # some rows fit, the others do not
    nbrs = fk.neighbours(pos, 2.1, room)
    assert nbrs.indices.size == nbrs.offsets[-1]
    assert_same_lists(nbrs, expected)


def test_room_must_be_one_count_per_particle():
    pos = perturbed_lattice(2, 6, 0.1, seed=1)
    with pytest.raises(ValueError, match="room must be a non-negative"):
        fk.neighbours(pos, 2.1, np.full(len(pos), -1, dtype=np.int64))
    with pytest.raises(ValueError, match="room must have shape"):
        fk.neighbours(pos, 2.1, np.zeros(3, dtype=np.int64))


@pytest.mark.parametrize("dim", [2, 3])
def test_particles_exactly_at_radius_are_neighbours(dim):
    # an integer lattice has many pairs at exactly 1, 2 and sqrt(5) apart
    pos = perturbed_lattice(dim, 9 if dim == 2 else 6, 0.0, seed=0)
    for radius in (1.0, 2.0, np.sqrt(5.0)):
        nbrs = fk.neighbours(pos, radius)
        expected = brute_force(pos, radius)
        assert_same_lists(nbrs, expected)
    centre = int(np.argmin(((pos - pos.mean(axis=0)) ** 2).sum(axis=1)))
    row = as_rows(fk.neighbours(pos, 2.0))[centre]
    assert (np.abs(((pos[row] - pos[centre]) ** 2).sum(axis=1) - 4.0) < 1e-12).any()


@pytest.mark.parametrize("dim", [2, 3])
def test_empty_cells_and_far_clusters(dim):
    rng = np.random.default_rng(7)
    left = rng.uniform(0.0, 3.0, size=(60, dim))
    right = rng.uniform(0.0, 3.0, size=(60, dim)) + 40.0
    pos = np.ascontiguousarray(np.concatenate([left, right]))
    nbrs = fk.neighbours(pos, 1.3)
    assert_same_lists(nbrs, brute_force(pos, 1.3))
    assert np.all(nbrs.indices[nbrs.offsets[60]:] >= 60), "the clusters must not see each other"


def test_single_particle_and_isolated_particles():
    pos = np.array([[0.0, 0.0], [10.0, 10.0], [20.0, 0.0]])
    nbrs = fk.neighbours(pos, 1.0)
    np.testing.assert_array_equal(nbrs.offsets, [0, 0, 0, 0])
    assert nbrs.nnz == 0
    one = fk.neighbours(np.zeros((1, 3)), 1.0)
    np.testing.assert_array_equal(one.offsets, [0, 0])


def test_indices_are_int64_and_rows_sorted():
    pos = perturbed_lattice(2, 12, 0.3, seed=5)
    nbrs = fk.neighbours(pos, 3.1)
    assert nbrs.offsets.dtype == np.int64 and nbrs.indices.dtype == np.int64
    for row in as_rows(nbrs):
        assert np.all(np.diff(row) > 0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("count_fraction", [1.0, 0.6, 0.0])
def test_sublist_equals_a_fresh_search_of_the_first_particles(dim, count_fraction):
    # the near list of the solver: radius 2.6 cut from a 4.5 list, over the pressure particles
    pos = perturbed_lattice(dim, 14 if dim == 2 else 7, 0.3, seed=11)
    wide = fk.neighbours(pos, 4.5)
    count = int(count_fraction * len(pos))
    sub = fk.sublist(pos, wide, 2.6, count)
    assert sub.n == count and sub.radius == 2.6
    assert_same_lists(sub, brute_force(pos[:count], 2.6))
    twin = ref.sublist(pos, wide, 2.6, count)
    np.testing.assert_array_equal(sub.offsets, twin.offsets)
    np.testing.assert_array_equal(sub.indices, twin.indices)


def test_sublist_refuses_a_radius_beyond_its_parent_and_a_bad_count():
    pos = perturbed_lattice(2, 6, 0.1, seed=1)
    wide = fk.neighbours(pos, 2.0)
    with pytest.raises(ValueError, match=r"exceeds the radius 2\.0"):
        fk.sublist(pos, wide, 2.5)
    with pytest.raises(ValueError, match=r"count = 37 must lie in \[0, 36\]"):
        fk.sublist(pos, wide, 1.5, 37)
    with pytest.raises(ValueError, match="nbrs has 36 rows but pos has 35"):
        fk.sublist(pos[:35], wide, 1.5)
