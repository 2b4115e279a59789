"""Every Fortran kernel against its NumPy twin, in 2-D and 3-D (Gotoh & Khayyer 2008 equations)."""

import numpy as np
import pytest
from conftest import perturbed_lattice

from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import ROLE_EXCLUDED, ROLE_UNKNOWN

# Both sides evaluate the same sums in a different order; double rounding error over
# O(100) terms stays far below this.
RELATIVE_TOLERANCE = 1e-12
RE_OVER_L0 = [2.1, 3.1, 4.0]


def assert_close(fortran, numpy_twin):
    assert fortran.dtype == np.float64
    assert fortran.shape == numpy_twin.shape
    scale = np.max(np.abs(numpy_twin))
    assert scale > 0.0, "the comparison would be empty"
    assert np.max(np.abs(fortran - numpy_twin)) <= RELATIVE_TOLERANCE * scale


@pytest.fixture
def setup(cloud):
    re = 3.1
    nbrs = fk.neighbours(cloud["pos"], 4.0)
    n0, lam = fk.reference_lattice(cloud["dim"], re)
    return cloud, nbrs, re, n0, lam


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re_over_l0", RE_OVER_L0)
def test_reference_lattice(dim, re_over_l0):
    n0, lam = fk.reference_lattice(dim, re_over_l0, 0.01)
    n0_ref, lam_ref = ref.reference_lattice(dim, re_over_l0, 0.01)
    assert n0 == pytest.approx(n0_ref, rel=RELATIVE_TOLERANCE)
    assert lam == pytest.approx(lam_ref, rel=RELATIVE_TOLERANCE)


def test_reference_lattice_by_hand():
    # re = 2.1 l0 in 2-D: 4 neighbours at l0 (w = 1.1), 4 at sqrt(2) l0, 4 at 2 l0 (w = 0.05)
    expected = 4 * 1.1 + 4 * (2.1 / np.sqrt(2.0) - 1.0) + 4 * 0.05
    assert fk.reference_lattice(2, 2.1)[0] == pytest.approx(expected, rel=1e-15)


def test_weight():
    r = np.array([0.1, 0.5, 1.0, 2.099, 2.1, 3.0])
    assert_close(fk.weight(r, 2.1), ref.weight(r, 2.1))
    assert fk.weight(np.array([2.1]), 2.1)[0] == 0.0


def test_number_density(setup):
    cloud, nbrs, re, _, _ = setup
    assert_close(fk.number_density(cloud["pos"], nbrs, re), ref.number_density(cloud["pos"], nbrs, re))


@pytest.mark.parametrize("name", ["gradient_standard", "gradient_cmps"])
def test_gradients(setup, name):
    cloud, nbrs, re, n0, _ = setup
    args = (cloud["pos"], cloud["p"], nbrs, re, n0)
    assert_close(getattr(fk, name)(*args), getattr(ref, name)(*args))


def test_laplacian_scalar_and_vector(setup):
    cloud, nbrs, re, n0, lam = setup
    pos = cloud["pos"]
    assert_close(fk.laplacian(pos, cloud["p"], nbrs, re, n0, lam), ref.laplacian(pos, cloud["p"], nbrs, re, n0, lam))
    assert_close(fk.laplacian(pos, cloud["u"], nbrs, re, n0, lam), ref.laplacian(pos, cloud["u"], nbrs, re, n0, lam))


def test_viscous_sbv(setup):
    cloud, nbrs, re, n0, _ = setup
    args = (cloud["pos"], cloud["u"], nbrs, re, n0, 1e-6)
    assert_close(fk.viscous_sbv(*args), ref.viscous_sbv(*args))


def test_number_density_rate(setup):
    cloud, nbrs, re, _, _ = setup
    args = (cloud["pos"], cloud["u"], nbrs, re)
    assert_close(fk.number_density_rate(*args), ref.number_density_rate(*args))


def test_ppe_sources(setup):
    cloud, nbrs, re, n0, _ = setup
    nd = fk.number_density(cloud["pos"], nbrs, re)
    assert_close(fk.ppe_source_density(nd, n0, 1000.0, 1e-3), ref.ppe_source_density(nd, n0, 1000.0, 1e-3))
    args = (cloud["pos"], cloud["u"], nbrs, re, n0, 1000.0, 1e-3)
    assert_close(fk.ppe_source_hs(*args), ref.ppe_source_hs(*args))


def test_ppe_roles(setup):
    cloud, nbrs, re, n0, _ = setup
    nd = fk.number_density(cloud["pos"], nbrs, re)
    roles = fk.ppe_roles(cloud["kind"], nd, n0, 0.97)
    np.testing.assert_array_equal(roles, ref.ppe_roles(cloud["kind"], nd, n0, 0.97))
    assert set(np.unique(roles)) == {0, 1, 2}, "the cloud should exercise every role"


def test_laplacian_matrix(setup):
    cloud, nbrs, re, n0, lam = setup
    nd = fk.number_density(cloud["pos"], nbrs, re)
    role = fk.ppe_roles(cloud["kind"], nd, n0, 0.97)
    args = (cloud["pos"], role, cloud["p"], nbrs, re, n0, lam)
    matrix, dirichlet = fk.laplacian_matrix(*args)
    matrix_ref, dirichlet_ref = ref.laplacian_matrix(*args)
    np.testing.assert_array_equal(matrix.indptr, matrix_ref.indptr)
    np.testing.assert_array_equal(matrix.indices, matrix_ref.indices)
    assert_close(matrix.data, matrix_ref.data)
    assert_close(dirichlet, dirichlet_ref)
    # the matrix is the Eq. 6 operator: applied to the unknown pressures and with the Dirichlet
    # part added, it reproduces the Laplacian of the pressure field at the unknowns
    unknown = role == ROLE_UNKNOWN
    p_in_ppe = np.where(role == ROLE_EXCLUDED, 0.0, cloud["p"])
    kept = role != ROLE_EXCLUDED
    sub = fk.neighbours(np.ascontiguousarray(cloud["pos"][kept]), nbrs.radius)
    lap = fk.laplacian(np.ascontiguousarray(cloud["pos"][kept]), np.ascontiguousarray(p_in_ppe[kept]), sub, re, n0, lam)
    assert_close(matrix @ cloud["p"][unknown] + dirichlet, lap[unknown[kept]])


@pytest.mark.parametrize("assembly", ["laplacian_matrix", "laplacian_matrix_hl"])
def test_matrix_rows_that_fill_their_room_match_the_twin(assembly):
    # every particle an unknown and the list cut at re: the rows of the interior hold every
    # neighbour and the diagonal, all the room the one-pass assembly sets apart for a row, so that
    # rows written one slot too far apart would overwrite each other
    pos = perturbed_lattice(2, 8, 0.1, seed=3)
    nbrs = fk.neighbours(pos, 3.1)
    role = np.zeros(len(pos), dtype=np.int64)
    p = np.random.default_rng(5).normal(size=len(pos))
    n0, lam = fk.reference_lattice(2, 3.1)
    constants = (n0, lam) if assembly == "laplacian_matrix" else (1.0,)
    matrix, dirichlet = getattr(fk, assembly)(pos, role, p, nbrs, 3.1, *constants)
    matrix_ref, dirichlet_ref = getattr(ref, assembly)(pos, role, p, nbrs, 3.1, *constants)
    assert np.count_nonzero(np.diff(matrix_ref.indptr) == np.diff(nbrs.offsets) + 1) > 0, "no row fills its room"
    np.testing.assert_array_equal(matrix.indptr, matrix_ref.indptr)
    np.testing.assert_array_equal(matrix.indices, matrix_ref.indices)
    assert_close(matrix.data, matrix_ref.data)
    np.testing.assert_array_equal(dirichlet, dirichlet_ref)


def test_matrix_is_symmetric_and_dominant(setup):
    cloud, nbrs, re, n0, lam = setup
    nd = fk.number_density(cloud["pos"], nbrs, re)
    role = fk.ppe_roles(cloud["kind"], nd, n0, 0.97)
    matrix, _ = fk.laplacian_matrix(cloud["pos"], role, cloud["p"], nbrs, re, n0, lam)
    assert abs(matrix - matrix.T).max() <= RELATIVE_TOLERANCE * abs(matrix).max()
    off_diagonal = abs(matrix).sum(axis=1).A1 - 2 * abs(matrix.diagonal())
    assert np.all(off_diagonal <= RELATIVE_TOLERANCE * abs(matrix).max())
