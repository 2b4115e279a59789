"""The scipy PPE solvers: agreement, refusal of singular systems, non-convergence reported."""

import numpy as np
import pytest
from conftest import perturbed_lattice

from mpsval.kernels import compiled as fk
from mpsval.kernels.constants import ROLE_DIRICHLET, ROLE_UNKNOWN
from mpsval.method import ppe


def system(dirichlet_band: bool = True):
    pos = perturbed_lattice(2, 24, 0.05, seed=9)
    nbrs = fk.neighbours(pos, 4.0)
    n0, lam = fk.reference_lattice(2, 4.0)
    edge = np.any((pos < 2.0) | (pos > 21.0), axis=1)
    role = np.where(edge & dirichlet_band, ROLE_DIRICHLET, ROLE_UNKNOWN).astype(np.int64)
    matrix, dirichlet = fk.laplacian_matrix(pos, role, np.zeros(len(pos)), nbrs, 4.0, n0, lam)
    rhs = np.random.default_rng(1).normal(size=matrix.shape[0]) - dirichlet
    return matrix, rhs


@pytest.mark.parametrize("smoother", ppe.SMOOTHERS)
def test_solvers_agree(smoother):
    matrix, rhs = system()
    direct = ppe.solve(matrix, rhs, "direct")
    assert direct.residual < 1e-12
    for solver in ("cg", "amg"):
        solution = ppe.solve(matrix, rhs, solver, tolerance=1e-10, smoother=smoother)
        assert solution.residual <= 1e-10
        # relative residual 1e-10 and a condition number below 1e4 here bound the error by 1e-6
        assert np.abs(solution.pressure - direct.pressure).max() <= 1e-6 * np.abs(direct.pressure).max()
    assert ppe.solve(matrix, rhs, "amg", tolerance=1e-10, smoother=smoother).iterations \
        < ppe.solve(matrix, rhs, "cg", tolerance=1e-10).iterations


def test_confined_fluid_is_refused_as_singular():
    matrix, rhs = system(dirichlet_band=False)
    with pytest.raises(ppe.PPEError, match="singular: 576 unknown particle"):
        ppe.solve(matrix, rhs, "direct")
    # with the compressibility term the same system has a unique solution
    solution = ppe.solve(matrix, rhs, "direct", compressibility_shift=1e-3)
    assert np.isfinite(solution.pressure).all()


def test_non_convergence_is_reported():
    matrix, rhs = system()
    with pytest.raises(ppe.PPEError, match="cg did not converge in 3 iterations"):
        ppe.solve(matrix, rhs, "cg", tolerance=1e-12, max_iterations=3)


def test_nan_right_hand_side_is_refused():
    matrix, rhs = system()
    rhs[0] = np.nan
    with pytest.raises(ppe.PPEError, match="NaN"):
        ppe.solve(matrix, rhs, "cg")


def test_v_cycle_is_pyamgs_own_cycle():
    # the preconditioner without pyamg's residual bookkeeping applies the same cycle
    matrix, _ = system()
    a = (-matrix).tocsr()
    cycle = ppe.VCycle(a)
    reference = cycle.hierarchy.aspreconditioner(cycle="V")
    for seed in range(3):
        b = np.random.default_rng(seed).normal(size=a.shape[0])
        np.testing.assert_allclose(cycle(b), reference.matvec(b), rtol=1e-12, atol=1e-12 * np.abs(reference.matvec(b)).max())


def shifted_systems():
    """Systems over changing subsets of one particle set, as in successive solver steps."""
    pos = perturbed_lattice(2, 24, 0.05, seed=9)
    nbrs = fk.neighbours(pos, 4.0)
    n0, lam = fk.reference_lattice(2, 4.0)
    rng = np.random.default_rng(4)
    for step in range(6):
        moved = np.ascontiguousarray(pos + rng.uniform(-0.02, 0.02, size=pos.shape) * step)
        edge = np.any((moved < 2.0 + 0.1 * step) | (moved > 21.0), axis=1)
        role = np.where(edge, ROLE_DIRICHLET, ROLE_UNKNOWN).astype(np.int64)
        matrix, dirichlet = fk.laplacian_matrix(moved, role, np.zeros(len(pos)), nbrs, 4.0, n0, lam)
        yield matrix, rng.normal(size=matrix.shape[0]) - dirichlet, np.flatnonzero(role == ROLE_UNKNOWN)


@pytest.mark.parametrize("reuse", ppe.HIERARCHY_REUSES)
def test_reused_hierarchy_solves_later_systems_to_tolerance(reuse):
    cache = ppe.HierarchyCache(24 * 24, reuse=reuse)
    for matrix, rhs, rows in shifted_systems():
        solution = ppe.solve(matrix, rhs, "amg", tolerance=1e-10, reuse=(cache, rows))
        direct = ppe.solve(matrix, rhs, "direct")
        assert solution.residual <= 1e-10
        # as in test_solvers_agree: residual 1e-10, condition number below 1e4
        assert np.abs(solution.pressure - direct.pressure).max() <= 1e-6 * np.abs(direct.pressure).max()
    # the unknown set changed at every step (the Dirichlet band widens), the hierarchy was kept
    assert cache.setups < 6


def test_hierarchy_is_rebuilt_when_iterations_grow():
    systems = list(shifted_systems())
    cache = ppe.HierarchyCache(24 * 24, setup_cost=1)
    first, last = systems[0], systems[-1]
    baseline = ppe.solve(*first[:2], "amg", tolerance=1e-10, reuse=(cache, first[2])).iterations
    stale = ppe.solve(*last[:2], "amg", tolerance=1e-10, reuse=(cache, last[2])).iterations
    assert stale > baseline, "the hierarchy of the first system must serve the last one less well"
    # a set-up costing one iteration is repaid by the first extra iteration: the next system sets up anew
    fresh = ppe.solve(*last[:2], "amg", tolerance=1e-10, reuse=(cache, last[2])).iterations
    assert cache.setups == 2
    assert fresh < stale


def test_kept_coarse_levels_below_the_later_matrix_serve_better_than_the_whole_kept_hierarchy():
    systems = list(shifted_systems())
    iterations = {}
    for reuse in ppe.HIERARCHY_REUSES:
        cache = ppe.HierarchyCache(24 * 24, setup_cost=10**6, reuse=reuse)  # never rebuilt
        iterations[reuse] = [ppe.solve(matrix, rhs, "amg", tolerance=1e-10, reuse=(cache, rows)).iterations
                             for matrix, rhs, rows in systems]
    assert iterations["coarse-levels"][0] == iterations["whole"][0]  # the set-up's own system
    assert sum(iterations["coarse-levels"]) < sum(iterations["whole"])


def cycle_and_vectors(smoother: str, seed: int):
    """The V-cycle of the test system's A = -L with ``smoother``, A, and two random vectors."""
    matrix, _ = system()
    a = (-matrix).tocsr()
    rng = np.random.default_rng(seed)
    return ppe.VCycle(a, smoother), a, rng, *rng.normal(size=(2, a.shape[0]))


def assert_symmetric_positive(operator, u, v):
    """<M u, v> = <u, M v> up to rounding, and <M u, u> > 0, as a CG preconditioner must be."""
    assert abs(operator(u) @ v - u @ operator(v)) <= 1e-12 * abs(operator(u) @ v)
    assert operator(u) @ u > 0.0


@pytest.mark.parametrize("smoother", ppe.SMOOTHERS)
def test_cycle_on_rows_is_the_cycle_on_its_own_matrix_and_symmetric_on_a_subset(smoother):
    cycle, a, rng, u, v = cycle_and_vectors(smoother, 8)
    everything = np.arange(a.shape[0])
    np.testing.assert_allclose(cycle.on_rows(a, everything)(u), cycle(u), rtol=1e-12,
                               atol=1e-12 * np.abs(cycle(u)).max())
    # on a later system over a subset of the rows: still symmetric positive, as CG needs
    rows = np.flatnonzero(rng.random(a.shape[0]) < 0.8)
    later = a[rows][:, rows] * 1.1
    on_rows = cycle.on_rows(later.tocsr(), rows)
    assert_symmetric_positive(on_rows, u[rows], v[rows])


def test_unknown_hierarchy_reuse_is_refused_by_name():
    with pytest.raises(ValueError, match="ppe_hierarchy_reuse = 'fine'; choose one of whole, coarse-levels"):
        ppe.HierarchyCache(10, reuse="fine")


def test_hierarchy_set_up_is_repeatable_and_leaves_numpys_stream_alone():
    matrix, _ = system()
    a = (-matrix).tocsr()
    b = np.random.default_rng(2).normal(size=a.shape[0])
    np.random.seed(5)
    expected_draw = np.random.rand()
    np.random.seed(5)
    first = ppe.VCycle(a)(b)
    assert np.random.rand() == expected_draw
    np.testing.assert_array_equal(ppe.VCycle(a.copy())(b), first)


def test_default_tolerance_error_is_far_below_the_pressure_scale(monkeypatch):
    """The PPE of a running dam break (dx = 10 mm, 40 steps in) solved at the default tolerance
    against the direct solution: the pressure error bound of the options' documentation."""
    from mpsval.cases.builtin import builtin_case
    from mpsval.method.options import method_options
    from mpsval.method.step import Simulation

    options = method_options("cmps-hs")
    sim = Simulation(builtin_case("dam-break-lobovsky"), options, 0.01)
    for _ in range(40):
        sim.step()
    captured = {}
    solve = ppe.solve

    def capture(matrix, rhs, *args, **kwargs):
        captured.update(matrix=matrix, rhs=rhs, shift=kwargs["compressibility_shift"])
        return solve(matrix, rhs, *args, **kwargs)

    monkeypatch.setattr(ppe, "solve", capture)
    sim.step()
    exact = solve(captured["matrix"], captured["rhs"], "direct", compressibility_shift=captured["shift"]).pressure
    pressure_scale = 1000.0 * 9.81 * 0.3  # rho g H of the column
    for solver, smoother in (("cg", "gauss-seidel"), *(("amg", smoother) for smoother in ppe.SMOOTHERS)):
        approximate = solve(captured["matrix"], captured["rhs"], solver, options.ppe_tolerance,
                            compressibility_shift=captured["shift"], smoother=smoother).pressure
        assert np.abs(approximate - exact).max() <= 1e-4 * pressure_scale, (solver, smoother)


@pytest.mark.parametrize("smoother", ["l1-jacobi", "l1-gauss-seidel"])
def test_threaded_smoothers_cycle_is_symmetric_positive_and_thread_independent(smoother):
    cycle, a, _, u, v = cycle_and_vectors(smoother, 3)
    assert_symmetric_positive(cycle, u, v)
    # the fine level is smoothed by the threaded kernel: the cycle is not the Gauss-Seidel one
    assert not np.allclose(cycle(u), ppe.VCycle(a)(u))
    before = fk.threads()[0]
    try:
        fk.set_threads(1)
        one = cycle(u)
        fk.set_threads(2)
        np.testing.assert_array_equal(ppe.VCycle(a, smoother)(u), one)
    finally:
        fk.set_threads(before)


def test_unknown_smoother_is_refused_by_name():
    matrix, _ = system()
    with pytest.raises(ValueError, match="ppe_smoother = 'jacobi'; choose one of gauss-seidel, l1-jacobi, l1-gauss-seidel"):
        ppe.VCycle((-matrix).tocsr(), "jacobi")


def test_cg_and_cycle_multiply_by_the_threaded_kernel_on_two_threads_with_the_same_bits(monkeypatch):
    matrix, rhs = system()
    products = []
    threaded = fk.csr_matvec

    def counted(*args):
        products.append(1)
        return threaded(*args)

    monkeypatch.setattr(fk, "csr_matvec", counted)
    before = fk.threads()[0]
    try:
        fk.set_threads(1)
        one = ppe.solve(matrix, rhs, "amg", tolerance=1e-10)
        assert not products  # scipy's product on one thread (the Gauss-Seidel cycle uses none of the kernel's)
        fk.set_threads(2)
        two = ppe.solve(matrix, rhs, "amg", tolerance=1e-10)
    finally:
        fk.set_threads(before)
    # the CG's product and the V-cycle's fine residual at every iteration
    assert len(products) >= 2 * two.iterations
    np.testing.assert_array_equal(two.pressure, one.pressure)


def test_padded_system_places_the_rows_and_fills_the_others_with_the_mean_diagonal():
    matrix, _ = system()
    a = (-matrix).tocsr()
    size = a.shape[0] + 40
    for rows in (np.arange(a.shape[0]) + 25, np.random.default_rng(6).permutation(size)[:a.shape[0]]):
        padded = ppe.padded_system(a, rows, size)
        dense = np.diag(np.full(size, a.diagonal().mean()))
        dense[np.ix_(rows, rows)] = a.toarray()
        np.testing.assert_array_equal(padded.toarray(), dense)
        assert padded.has_canonical_format  # each row's columns rising, as pyamg's set-up was measured with
        np.testing.assert_array_equal(np.diff(padded.indptr), np.count_nonzero(dense, axis=1))
