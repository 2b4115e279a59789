"""The sparse kernels of the PPE solve (mps_sparse): the CSR product equal bit for bit
to scipy's and the same at 1 and 2 threads, the l1-Jacobi and hybrid l1-Gauss-Seidel smoothers
against their NumPy twins, and the checks of the matrix they take."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import perturbed_lattice
from pyamg.relaxation.relaxation import gauss_seidel

from mpsval.kernels import compiled as fk
from mpsval.kernels import twins
from mpsval.kernels.constants import ROLE_DIRICHLET, ROLE_UNKNOWN


def ppe_system():
    """A = -L of the Eq. 6 matrix on a perturbed lattice with a Dirichlet band (SPD)."""
    pos = perturbed_lattice(2, 40, 0.1, seed=3)
    nbrs = fk.neighbours(pos, 4.0)
    n0, lam = fk.reference_lattice(2, 4.0)
    edge = np.any((pos < 2.0) | (pos > 37.0), axis=1)
    role = np.where(edge, ROLE_DIRICHLET, ROLE_UNKNOWN).astype(np.int64)
    matrix, _ = fk.laplacian_matrix(pos, role, np.zeros(len(pos)), nbrs, 4.0, n0, lam)
    return (-matrix).tocsr()


def at_threads(count, call):
    before = fk.threads()[0]
    fk.set_threads(count)
    try:
        return call()
    finally:
        fk.set_threads(before)


def test_product_equals_scipys_bit_for_bit_at_one_and_two_threads():
    a = ppe_system()
    rectangular = sp.random(300, 500, density=0.05, random_state=2, format="csr")
    for matrix in (a, rectangular):
        x = np.random.default_rng(1).normal(size=matrix.shape[1])
        expected = matrix @ x
        m = fk.CsrMatrix(matrix)
        for threads in (1, 2):
            np.testing.assert_array_equal(at_threads(threads, lambda m=m, x=x: fk.csr_matvec(m, x)), expected)
    np.testing.assert_array_equal(fk.csr_matvec(fk.CsrMatrix(a), x := np.ones(a.shape[1])), twins.csr_matvec(a, x))


def test_l1_jacobi_matches_its_twin_is_thread_independent_and_converges():
    a = ppe_system()
    m = fk.CsrMatrix(a)
    inverse = fk.csr_l1_inverse(m)
    np.testing.assert_allclose(inverse, twins.csr_l1_inverse(a), rtol=1e-15)
    rng = np.random.default_rng(5)
    exact, x0 = rng.normal(size=(2, a.shape[0]))
    b = a @ exact
    one = at_threads(1, lambda: fk.l1_jacobi(m, inverse, b, x0, 5))
    np.testing.assert_array_equal(at_threads(2, lambda: fk.l1_jacobi(m, inverse, b, x0, 5)), one)
    np.testing.assert_allclose(one, twins.l1_jacobi(a, inverse, b, x0, 5), rtol=0, atol=1e-12 * np.abs(one).max())
    # the error falls in the energy norm at every sweep (l1-Jacobi converges for any SPD matrix)
    errors = [np.sqrt((x - exact) @ a @ (x - exact)) for x in (fk.l1_jacobi(m, inverse, b, x0, k) for k in range(5))]
    assert all(later < earlier for earlier, later in itertools.pairwise(errors))
    np.testing.assert_array_equal(fk.l1_jacobi(m, inverse, b, x0, 0), x0)


@pytest.mark.parametrize("block_rows", [1, 97, 10**6])
def test_l1_gauss_seidel_matches_its_twin_is_thread_independent_and_converges(block_rows):
    a = ppe_system()
    m = fk.CsrMatrix(a)
    inverse = fk.csr_block_l1_inverse(m, block_rows)
    np.testing.assert_allclose(inverse, twins.csr_block_l1_inverse(a, block_rows), rtol=1e-15)
    rng = np.random.default_rng(6)
    exact, x0 = rng.normal(size=(2, a.shape[0]))
    b = a @ exact
    for reverse in (False, True):
        one = at_threads(1, lambda r=reverse: fk.l1_gauss_seidel(m, inverse, b, x0, block_rows, r))
        np.testing.assert_array_equal(at_threads(2, lambda r=reverse: fk.l1_gauss_seidel(m, inverse, b, x0, block_rows, r)),
                                      one)
        np.testing.assert_allclose(one, twins.l1_gauss_seidel(a, inverse, b, x0, block_rows, reverse), rtol=0,
                                   atol=1e-12 * np.abs(one).max())
    # the error falls in the energy norm at every sweep (l1-Gauss-Seidel converges for any SPD matrix)
    x, errors = x0, []
    for sweep in range(6):
        errors.append(np.sqrt((x - exact) @ a @ (x - exact)))
        x = fk.l1_gauss_seidel(m, inverse, b, x, block_rows, reverse=sweep % 2 == 1)
    assert all(later < earlier for earlier, later in itertools.pairwise(errors))


def test_l1_gauss_seidel_in_one_block_is_gauss_seidel_and_in_blocks_of_one_row_is_l1_jacobi():
    a = ppe_system()
    m = fk.CsrMatrix(a)
    rng = np.random.default_rng(7)
    b, x0 = rng.normal(size=(2, a.shape[0]))
    for sweep in ("forward", "backward"):
        expected = x0.copy()
        gauss_seidel(a, expected, b, sweep=sweep)
        whole = fk.l1_gauss_seidel(m, fk.csr_block_l1_inverse(m, a.shape[0]), b, x0, a.shape[0], sweep == "backward")
        np.testing.assert_allclose(whole, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    single = fk.l1_gauss_seidel(m, fk.csr_block_l1_inverse(m, 1), b, x0, 1)
    np.testing.assert_allclose(single, fk.l1_jacobi(m, fk.csr_l1_inverse(m), b, x0, 1), rtol=1e-13)


def test_an_empty_row_gets_a_zero_l1_inverse_and_keeps_its_value():
    a = sp.csr_matrix(np.array([[2.0, -1.0, 0.0], [0.0, 0.0, 0.0], [0.0, -1.0, 3.0]]))
    m = fk.CsrMatrix(a)
    inverse = fk.csr_l1_inverse(m)
    np.testing.assert_array_equal(inverse, [1.0 / 3.0, 0.0, 0.25])
    x = fk.l1_jacobi(m, inverse, np.ones(3), np.array([0.0, 7.0, 0.0]), 2)
    assert x[1] == 7.0


def test_bad_matrices_and_vectors_are_refused_by_name():
    a = sp.csr_matrix(np.eye(3))
    bad_column = sp.csr_matrix((np.ones(3), np.array([0, 1, 5]), np.array([0, 1, 2, 3])), shape=(3, 6))
    bad_column.indices[2] = 7  # outside the 6 columns (scipy does not check after construction)
    with pytest.raises(ValueError, match=r"column index lies outside 0\.\.5"):
        fk.CsrMatrix(bad_column)
    with pytest.raises(ValueError, match="NaN or Inf"):
        fk.CsrMatrix(sp.csr_matrix(np.diag([1.0, np.nan, 1.0])))
    m = fk.CsrMatrix(a)
    with pytest.raises(ValueError, match="x"):
        fk.csr_matvec(m, np.ones(4))
    with pytest.raises(ValueError, match="sweeps must be a non-negative integer"):
        fk.l1_jacobi(m, np.ones(3), np.ones(3), np.zeros(3), -1)
    with pytest.raises(ValueError, match="square"):
        fk.l1_jacobi(fk.CsrMatrix(sp.csr_matrix(np.ones((2, 3)))), np.ones(2), np.ones(2), np.zeros(2), 1)
    with pytest.raises(ValueError, match="block_rows must be a positive integer, got 0"):
        fk.csr_block_l1_inverse(m, 0)
    with pytest.raises(ValueError, match=r"block_rows must be a positive integer, got 1\.5"):
        fk.l1_gauss_seidel(m, np.ones(3), np.ones(3), np.zeros(3), 1.5)
    with pytest.raises(ValueError, match="l1_gauss_seidel needs a square matrix"):
        fk.l1_gauss_seidel(fk.CsrMatrix(sp.csr_matrix(np.ones((2, 3)))), np.ones(2), np.ones(2), np.zeros(2), 1)
