"""Free-surface stabilisation by virtual surface particles (mpsval.method.stages.surface_stabilisation; after Shibata et al.
2015, form derived in fortran/mps_virtual_surface.f90): the kernels against their twins and hand
lattice sums, the completed matrix rows and number density on a regular lattice, the repulsion of a
surface pair that closes in, and the still tank with the option on."""

import math

import numpy as np
import pytest
from conftest import lattice_points
from test_kernels import RE_OVER_L0, assert_close

from mpsval.cases.builtin import builtin_case
from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import KIND_FLUID, ROLE_DIRICHLET, ROLE_UNKNOWN
from mpsval.method import ppe
from mpsval.method.options import method_options
from mpsval.method.step import Simulation
from mpsval.vv import convergence as cv
from mpsval.vv import distributions as dist
from mpsval.vv.operators import OPERATORS

#: lattice sums of O(100) double terms in another order agree to a few ulp of their largest term
ROUND_OFF = 1e-12
L0 = 0.01


# --- the kernels against their twins and hand sums ---------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re_over_l0", RE_OVER_L0)
def test_lattice_constants_against_hand_sums(dim, re_over_l0):
    k, r = lattice_points(dim, re_over_l0)
    w = re_over_l0 / r - 1.0
    above = k[:, -1] > 0
    flat = fk.lattice_surface_void_density(dim, re_over_l0)
    assert flat == pytest.approx(w[above].sum(), rel=ROUND_OFF)
    assert flat == pytest.approx(ref.lattice_surface_void_density(dim, re_over_l0), rel=ROUND_OFF)
    # a particle on a flat lattice surface keeps the points with last coordinate <= 0: n0 - V_flat
    n0, _ = fk.reference_lattice(dim, re_over_l0)
    assert n0 - flat == pytest.approx(w[~above].sum(), rel=ROUND_OFF)
    # the HL pair weight re/r^3 (dimensional: l0 = 0.01 m)
    re = re_over_l0 * L0
    hl = fk.lattice_hl_weight_sum(dim, re_over_l0, L0)
    assert hl == pytest.approx((re / (r * L0) ** 3).sum(), rel=ROUND_OFF)
    assert hl == pytest.approx(ref.lattice_hl_weight_sum(dim, re_over_l0, L0), rel=ROUND_OFF)


def test_flat_surface_value_in_two_dimensions_by_hand():
    # re = 2.1 l0: above the particle (0, 1), (+-1, 1) and (0, 2)
    assert fk.lattice_surface_void_density(2, 2.1) == pytest.approx(
        1.1 + 2 * (2.1 / math.sqrt(2.0) - 1.0) + 0.05, rel=1e-14)


@pytest.fixture(params=RE_OVER_L0)
def setup(cloud, request):
    re = request.param
    nbrs = fk.neighbours(cloud["pos"], 4.0)
    surface = np.random.default_rng(3).integers(0, 2, len(cloud["pos"])).astype(np.int64)
    return cloud, nbrs, re, surface


def test_void_weights_match_their_twins(setup):
    cloud, nbrs, re, surface = setup
    n0, _ = fk.reference_lattice(cloud["dim"], re)
    hl = fk.lattice_hl_weight_sum(cloud["dim"], re)
    args = (cloud["pos"], surface, nbrs, re)
    eq6 = fk.void_weight(*args, n0)
    assert_close(eq6, ref.void_weight(*args, n0))
    assert_close(fk.void_weight_hl(*args, hl), ref.void_weight_hl(*args, hl))
    assert not eq6[surface == 0].any() and (eq6[surface == 1] > 0.0).any()


@pytest.mark.parametrize("dim", [2, 3])
def test_void_weight_vanishes_where_the_row_is_denser_than_the_lattice(dim):
    # a lattice compressed to 0.9 l0 (re and the lattice sums of l0): inside, sum_j w_ij > n0
    pos = 0.9 * dist.lattice(dim, 12 if dim == 2 else 8, 12.0 if dim == 2 else 8.0)
    nbrs = fk.neighbours(pos, 2.1)
    n0, _ = fk.reference_lattice(dim, 2.1)
    surface = np.ones(len(pos), dtype=np.int64)
    void = fk.void_weight(pos, surface, nbrs, 2.1, n0)
    np.testing.assert_array_equal(void, ref.void_weight(pos, surface, nbrs, 2.1, n0))
    inside = dist.interior(pos, 0.9 * len(pos) ** (1 / dim), 2.1)
    assert inside.any() and not void[inside].any() and (void[~inside] > 0.0).any()


def test_virtual_number_density_matches_its_twin(setup):
    cloud, nbrs, re, surface = setup
    n0, _ = fk.reference_lattice(cloud["dim"], re)
    flat = fk.lattice_surface_void_density(cloud["dim"], re)
    nd = fk.number_density(cloud["pos"], nbrs, re)
    virtual = fk.virtual_number_density(surface, nd, n0, flat)
    np.testing.assert_array_equal(virtual, ref.virtual_number_density(surface, nd, n0, flat))
    assert not virtual[surface == 0].any()
    # the three branches: the whole V_flat (deficit larger), the deficit, nothing (denser than n0)
    nd = n0 - np.array([2.0 * flat, 0.5 * flat, -1.0])
    np.testing.assert_array_equal(fk.virtual_number_density(np.ones(3, dtype=np.int64), nd, n0, flat),
                                  [flat, n0 - nd[1], 0.0])


def test_void_weight_is_bitwise_the_same_for_any_thread_count(setup):
    cloud, nbrs, re, surface = setup
    n0, _ = fk.reference_lattice(cloud["dim"], re)
    threads_before = fk.threads()[0]
    try:
        results = []
        for threads in (1, 2):
            fk.set_threads(threads)
            results.append(fk.void_weight(cloud["pos"], surface, nbrs, re, n0))
    finally:
        fk.set_threads(threads_before)
    assert results[0].tobytes() == results[1].tobytes()


def test_wrappers_refuse_bad_arguments(setup):
    cloud, nbrs, re, surface = setup
    with pytest.raises(ValueError, match="surface must be 0 or 1"):
        fk.void_weight(cloud["pos"], 2 * surface, nbrs, re, 1.0)
    with pytest.raises(ValueError, match="lattice_sum"):
        fk.void_weight(cloud["pos"], surface, nbrs, re, 0.0)
    with pytest.raises(ValueError, match="dim must be 2 or 3"):
        fk.lattice_surface_void_density(4, 2.1)
    with pytest.raises(ValueError, match=r"re = 5\.0 exceeds"):
        fk.void_weight_hl(cloud["pos"], surface, nbrs, 5.0, 1.0)


# --- the completed rows on a regular lattice -----------------------------------------------------------

class Block:
    """A regular block of fluid (spacing L0, no walls) and the constants of the options at that
    spacing: what Simulation computes for a case, recomputed here for the block's own l0 and dim."""

    def __init__(self, dim, per_side, laplacian="standard"):
        self.dim = dim
        self.options = method_options("cmps", {"free_surface_stabilisation": "virtual-particles",
                                               "laplacian": laplacian})
        self.pos = dist.lattice(dim, per_side, per_side * L0)
        o = self.options
        self.re_n, self.re_lap = o.re_n_over_l0 * L0, o.re_lap_over_l0 * L0
        self.n0_n, _ = fk.reference_lattice(dim, o.re_n_over_l0, L0)
        self.n0_lap, self.lam = fk.reference_lattice(dim, o.re_lap_over_l0, L0)
        self.nbrs = fk.neighbours(self.pos, self.re_lap)
        self.nd = fk.number_density(self.pos, self.nbrs, self.re_n)
        self.role = fk.ppe_roles(np.zeros(len(self.pos), dtype=np.int64), self.nd, self.n0_n, o.beta)
        self.surface = (self.role == ROLE_DIRICHLET).astype(np.int64)
        self.flat = fk.lattice_surface_void_density(dim, o.re_n_over_l0)


@pytest.mark.parametrize("dim, per_side", [(2, 14), (3, 10)])
@pytest.mark.parametrize("re_lap", [2.1, 4.0])
def test_every_surface_row_of_a_lattice_block_has_the_full_lattice_diagonal(dim, per_side, re_lap):
    """The void completed on the lattice is exactly what the row lacks: diagonal -c n0 (Eq. 6) or
    -C S_HL (HL) at every surface row, corners and edges included; the other rows keep theirs."""
    for laplacian in ("standard", "hl-normalised"):
        b = Block(dim, per_side, laplacian)
        re = re_lap * L0
        n0, lam = fk.reference_lattice(dim, re_lap, L0)
        unknown = np.full(len(b.pos), ROLE_UNKNOWN, dtype=np.int64)
        p = np.zeros(len(b.pos))
        if laplacian == "standard":
            c, lattice_sum = 2.0 * dim / (n0 * lam), n0
            matrix, _ = fk.laplacian_matrix(b.pos, unknown, p, b.nbrs, re, n0, lam)
            void = fk.void_weight(b.pos, b.surface, b.nbrs, re, lattice_sum)
        else:
            c = fk.hl_normalised_coefficient(dim, re, fk.lattice_inverse_distance_sum(dim, re_lap, L0))
            lattice_sum = fk.lattice_hl_weight_sum(dim, re_lap, L0)
            matrix, _ = fk.laplacian_matrix_hl(b.pos, unknown, p, b.nbrs, re, c)
            void = fk.void_weight_hl(b.pos, b.surface, b.nbrs, re, lattice_sum)
        before = matrix.diagonal().copy()
        ppe.add_to_diagonal(matrix, -c * void)
        on = b.surface == 1
        assert on.sum() > 0 and (~on).sum() > 0
        np.testing.assert_allclose(matrix.diagonal()[on], -c * lattice_sum, rtol=ROUND_OFF)
        np.testing.assert_array_equal(matrix.diagonal()[~on], before[~on])
        assert matrix.has_sorted_indices


def ppe_matrix(sim, pos, ppe_role, nbrs, surface):
    """The PPE matrix the step assembles: the Laplacian's, completed at the rows ``surface``."""
    matrix, dirichlet = sim.stages.laplacian.matrix(pos, ppe_role, np.zeros(sim.particles.n), nbrs)
    sim.stages.stabilisation.complete_matrix(matrix, ppe_role, pos, surface, nbrs, sim.stages.laplacian)
    return matrix, dirichlet


@pytest.mark.parametrize("laplacian", ["standard", "hl", "hl-normalised"])
def test_the_solver_completes_the_surface_rows(laplacian):
    """The PPE matrix of the solver's stages on the still tank's initial lattice: a surface row's diagonal is -c times
    the lattice sum less what its left-out dummies carry (they count as present in the deficit)."""
    sim = Simulation(builtin_case("hydrostatic"),
                     method_options("cmps", {"free_surface_stabilisation": "virtual-particles",
                                             "laplacian": laplacian}), 0.02)
    part = sim.particles
    lists, _ = sim.cache.get(part.pos)
    flags = sim.classify(part.pos, lists)
    role, surface, ppe_role = flags.role, flags.surface, flags.ppe_role
    assert surface.sum() == 10 and (part.kind[surface] == KIND_FLUID).all()
    assert (role[part.kind != KIND_FLUID] == ROLE_DIRICHLET).any(), "walls above the water stay Dirichlet"
    matrix, _ = ppe_matrix(sim, part.pos, ppe_role, lists.wide, surface)
    plain, _ = ppe_matrix(sim, part.pos, ppe_role, lists.wide, np.zeros(part.n, dtype=bool))
    rows = surface[ppe_role == ROLE_UNKNOWN]
    if laplacian == "standard":
        c, pair = 2.0 * sim.dim / (sim.lattice.n0_lap * sim.lattice.lam), lambda r: ref.weight(r, sim.lattice.re_lap)
    else:
        c, pair = sim.stages.laplacian.coefficient, lambda r: sim.lattice.re_lap / r**3
    i, j = lists.wide.rows(), lists.wide.indices
    r = np.linalg.norm(part.pos[j] - part.pos[i], axis=1)
    dummy = (r < sim.lattice.re_lap) & (part.kind[j] == 2) & surface[i]
    dummies = np.bincount(i[dummy], weights=pair(r[dummy]), minlength=part.n)[surface]
    np.testing.assert_allclose(matrix.diagonal()[rows], -c * (sim.stages.laplacian.lattice_sum - dummies), rtol=ROUND_OFF)
    np.testing.assert_array_equal(matrix.diagonal()[~rows], plain.diagonal()[~rows])
    assert (matrix - plain).count_nonzero() == rows.sum(), "only the surface rows' diagonal changes"


def test_the_solver_source_of_a_still_lattice_surface_vanishes():
    """The still tank's initial lattice, cmps (Eq. 10 source): every surface row's source is zero, the
    corners beside the walls included (a wall particle above the water fills part of their void, and
    the deficit bounds V_i); without the virtual particles the rows would see a deficit of V_flat."""
    sim = Simulation(builtin_case("hydrostatic"),
                     method_options("cmps", {"free_surface_stabilisation": "virtual-particles"}), 0.02)
    part, dt = sim.particles, 1e-3
    lists, _ = sim.cache.get(part.pos)
    flags = sim.classify(part.pos, lists)
    nd, surface = flags.number_density, flags.surface
    virtual = sim.stages.stabilisation.virtual_density(surface, nd)
    plain = sim.stages.source.source(part.pos, part.vel, lists.near, nd, flags.role, dt)
    source = sim.source(part.pos, part.vel, lists, flags, None, dt)
    scale = sim.options.density_relaxation * sim.case.rho / dt**2
    assert np.abs(source[surface]).max() <= ROUND_OFF * scale
    flat = np.isclose(virtual, sim.lattice.void_density_flat, rtol=ROUND_OFF)
    assert flat[surface].sum() == surface.sum() - 2, "all but the two corners get V_flat"
    np.testing.assert_allclose((plain - source)[surface & flat],
                               scale * sim.lattice.void_density_flat / sim.lattice.n0_n, rtol=ROUND_OFF)


@pytest.mark.parametrize("dim, per_side", [(2, 14), (3, 10)])
def test_completed_density_of_a_flat_lattice_surface_is_n0(dim, per_side):
    """The top face of a lattice block (away from its edges): V_i = V_flat, n* + V_i = n0 and the
    density-error source vanishes; at the edges and corners the void is larger than V_flat."""
    b = Block(dim, per_side)
    length = per_side * L0
    top = np.isclose(b.pos[:, -1], b.pos[:, -1].max())
    face = top & np.all(np.abs(b.pos[:, :-1] - length / 2) < length / 2 - b.re_n, axis=1)
    assert face.any() and (b.surface[top] == 1).all()
    virtual = fk.virtual_number_density(b.surface, b.nd, b.n0_n, b.flat)
    np.testing.assert_allclose(virtual[face], b.flat, rtol=ROUND_OFF)
    np.testing.assert_allclose(b.nd[face] + virtual[face], b.n0_n, rtol=ROUND_OFF)
    edge = top & ~face
    assert (b.nd[edge] + virtual[edge] < b.n0_n * (1.0 - 1e-3)).all(), "a convex edge's void exceeds V_flat"


# --- a surface pair that closes in --------------------------------------------------------------------

def surface_pressure_with_pair(stabilisation, gap_over_l0):
    """The PPE of the still tank's initial lattice (dx = L0, cmps, dt = 1e-3 s) with a uniform source
    -2 rho g/H at every unknown besides Eq. 10's (a pressurised tank, so that the surface carries
    pressure without a run), after the top-row particle right of the middle has moved towards its left
    neighbour to ``gap_over_l0`` l0: the pressure of the top fluid row, left to right, the pair's two
    indices in it, and the horizontal acceleration -grad_x p/rho of the row."""
    sim = Simulation(builtin_case("hydrostatic"),
                     method_options("cmps", {"free_surface_stabilisation": stabilisation}), L0)
    part, nf = sim.particles, sim.n_fluid
    pos = part.pos.copy()
    z = pos[:nf, -1]
    top = np.flatnonzero(np.isclose(z, z.max()))
    top = top[np.argsort(pos[top, 0])]
    left, right = top[len(top) // 2 - 1], top[len(top) // 2]
    pos[right, 0] = pos[left, 0] + gap_over_l0 * L0
    lists, _ = sim.cache.fresh().get(pos)
    flags = sim.classify(pos, lists)
    role, surface, ppe_role, unknown = flags.role, flags.surface, flags.ppe_role, flags.unknown
    dt, rho = 1e-3, 1000.0
    source = np.full(part.n, -2.0 * rho * 9.81 / 0.2) + sim.source(pos, part.vel, lists, flags, None, dt)
    matrix, dirichlet = ppe_matrix(sim, pos, ppe_role, lists.wide, surface)
    p = np.zeros(part.n)
    p[unknown] = ppe.solve(matrix, source[unknown] - dirichlet, "direct").pressure
    np.maximum(p, 0.0, out=p)
    npr = sim.n_pressure
    grad = sim.pressure_gradient(pos[:npr], p[:npr], lists.pressure, role[:npr])
    where = {index: k for k, index in enumerate(top)}
    return p[top], (where[left], where[right]), -grad[top, 0] / rho


GAPS = (0.7, 0.6, 0.55, 0.5)


def test_a_surface_pair_that_closes_in_gets_a_rising_pressure_and_repels():
    """With virtual particles the pair's pressure rises continuously as it closes in (from 0.7 to
    0.5 l0), it repels from 0.6 l0 on, and at 0.5 l0 its pressure is above the row's mean and above its
    own on the lattice. With p = 0 on the free surface the pair, still flagged down to 0.55 l0, has no
    pressure of its own: at 0.6 l0 the left one is pushed towards the right one, not away."""
    rho_g_l0 = 1000.0 * 9.81 * L0
    p_lattice, (left, right), _ = surface_pressure_with_pair("virtual-particles", 1.0)
    assert (p_lattice > 0.0).all(), "surface particles carry a positive pressure"
    pair_sum = []
    for gap in GAPS:
        p, _, accel = surface_pressure_with_pair("virtual-particles", gap)
        p_none, _, accel_none = surface_pressure_with_pair("none", gap)
        print(f"gap {gap}: pair {p[[left, right]] / rho_g_l0} rho g l0, a_x {accel[[left, right]]}; "
              f"with none {p_none[[left, right]] / rho_g_l0}, a_x {accel_none[[left, right]]}")
        pair_sum.append(p[[left, right]].sum())
        if gap <= 0.6:
            assert accel[left] < 0.0 < accel[right], f"{gap}: the pair pushes itself apart"
        if gap >= 0.55:
            assert not p_none[[left, right]].any()
        if gap == 0.6:
            assert accel_none[left] > 0.0, "without the option the pair does not repel"
    assert np.all(np.diff(pair_sum) > 0.0), pair_sum
    assert p[[left, right]].mean() > max(p.mean(), p_lattice[[left, right]].max())


def test_a_pair_closer_than_the_flat_deficit_allows_gets_a_density_source():
    """On a flat 2-D lattice surface (re_n = 2.1 l0) the pair's own number density passes n0 once
    w(r) - w(l0) > V_flat, r < 0.498 l0: then its source is positive, before it is not."""
    flat, re = fk.lattice_surface_void_density(2, 2.1), 2.1
    n0, _ = fk.reference_lattice(2, 2.1)
    threshold = re / (1.0 + flat + (re - 1.0))
    assert threshold == pytest.approx(0.4977, abs=1e-4)
    for gap, compressed in ((threshold - 0.01, True), (threshold + 0.01, False)):
        pos = dist.lattice(2, 14, 14.0)
        top = np.flatnonzero(np.isclose(pos[:, 1], pos[:, 1].max()))
        top = top[np.argsort(pos[top, 0])]
        pos[top[7], 0] = pos[top[6], 0] + gap
        nbrs = fk.neighbours(pos, re)
        nd = fk.number_density(pos, nbrs, re)
        surface = np.zeros(len(pos), dtype=np.int64)
        surface[top] = 1
        completed = nd + fk.virtual_number_density(surface, nd, n0, flat)
        assert (completed[top[6]] > n0 * (1.0 + 1e-6)) == compressed, gap


# --- the still tank --------------------------------------------------------------------------------------

def test_still_tank_surface_pressure_and_field_error():
    """The built-in tank (H = 0.2 m) at dx = H/10, cmps with the option, 600 steps (0.6 s at dt_max).

    Over 0.3-0.6 s the top row's time-mean pressure is positive and within the lattice bound of its
    hydrostatic value rho g (H - z): with its neighbours hydrostatic, a surface row whose void holds
    particles at 0 instead of the field's negative extrapolation rho g l0 (1/2 - k) (k the height
    above the row in l0) rises by (rho g l0/n0) sum_void w (k - 1/2) (0.35 rho g l0 at re_lap = 4 l0
    in 2-D). The time-mean field error of each half stays below 0.12 (this run gave 0.049 / 0.075 when
    the test was written, the same run with free_surface_stabilisation = none 0.099 / 0.169: the bound
    also fails when the option is off)."""
    case = builtin_case("hydrostatic")
    sim = Simulation(case, method_options("cmps", {"free_surface_stabilisation": "virtual-particles"}), 0.02)
    nf, steps, rho_g = sim.n_fluid, 600, case.rho * 9.81
    k, r = lattice_points(2, sim.options.re_lap_over_l0)
    above = k[:, 1] > 0
    bound = rho_g * sim.dx * ((sim.options.re_lap_over_l0 / r[above] - 1.0) * (k[above, 1] - 0.5)).sum() / sim.lattice.n0_lap
    assert bound == pytest.approx(0.35 * rho_g * sim.dx, rel=0.01)
    top = np.isclose(sim.particles.pos[:nf, 1], sim.particles.pos[:nf, 1].max())
    errors = []
    for _ in range(2):
        pressure, height = np.zeros(nf), np.zeros(nf)
        for _ in range(steps // 2):
            sim.step()
            pressure += sim.particles.p[:nf] / (steps // 2)
            height += sim.particles.pos[:nf, 1] / (steps // 2)
        errors.append(np.sqrt(np.mean(((pressure - rho_g * (0.2 - height)) / (rho_g * 0.2)) ** 2)))
    surface, hydrostatic = pressure[top].mean(), rho_g * (0.2 - height[top]).mean()
    print(f"top row {surface / (rho_g * sim.dx):.3f} rho g l0 (hydrostatic {hydrostatic / (rho_g * sim.dx):.3f}, "
          f"bound {bound / (rho_g * sim.dx):.3f}); field error {errors}")
    assert surface > 0.0
    assert abs(surface - hydrostatic) <= bound
    assert max(errors) <= 0.12


# --- the registry ------------------------------------------------------------------------------------------

VIRTUAL = [op for op in OPERATORS if op.name.startswith("virtual_surface")]


def test_registry_entries_are_exact_on_the_lattice():
    assert {op.name for op in VIRTUAL} == {"virtual_surface_laplacian", "virtual_surface_laplacian_hl",
                                           "virtual_surface_number_density"}
    ratios = cv.consistency((2, 3), RE_OVER_L0)
    for op in VIRTUAL:
        for field in op.consistency_fields:
            one = ratios.sel(consistency_check=f"{op.name}:{field(2).name}")
            np.testing.assert_allclose(one.consistency_ratio, 1.0, atol=ROUND_OFF)
            assert float(one.consistency_residual.max()) <= ROUND_OFF


def test_error_compensation_sees_the_completed_number_density():
    """ECS at the still tank's initial lattice with an expanding velocity (Dn/Dt /= 0 at the surface):
    the surface rows' completed n_k is n0, so e = 0 and their ECS vanishes; with the raw n_k
    (e = -V_flat/n0 on the flat rows) it would be s rho/(n0 dt) 2 e Dn/Dt."""
    sim = Simulation(builtin_case("hydrostatic"),
                     method_options("cmps-hs", {"free_surface_stabilisation": "virtual-particles",
                                                "error_compensation": "ecs"}), 0.02)
    part, dt = sim.particles, 1e-3
    lists, _ = sim.cache.get(part.pos)
    vel = np.zeros_like(part.vel)
    # expanding (Dn/Dt < 0): with the raw deficit e < 0, n moves away from n0 and ECS is 2 e Dn/Dt
    vel[: sim.n_fluid] = 0.3 * (part.pos[: sim.n_fluid] - [0.1, 0.0])
    stages = sim.stages
    nd, rate = stages.compensation.start(part.pos, vel, lists.near, stages.source)
    surface = sim.classify(part.pos, lists).surface
    assert np.abs(rate[surface]).min() > 0.0

    def compensation(rows):
        total = np.zeros(part.n)
        stages.compensation.add(total, (nd, rate), rows, stages.stabilisation, stages.source, dt)
        return total

    completed, raw = compensation(surface), compensation(np.zeros_like(surface))
    scale = sim.case.rho / (sim.lattice.n0_n * dt) * np.abs(rate[surface]).max()
    assert np.abs(completed[surface]).max() <= ROUND_OFF * scale
    flat = surface & np.isclose(stages.stabilisation.virtual_density(surface, nd), sim.lattice.void_density_flat,
                                rtol=ROUND_OFF)
    assert flat.sum() == surface.sum() - 2
    assert np.abs(raw[flat]).min() > 0.1 * scale * sim.lattice.void_density_flat / sim.lattice.n0_n
    np.testing.assert_array_equal(completed[~surface], raw[~surface])


def test_the_step_applies_the_void_gradient_term_of_the_flagged_particles():
    """One step of the still tank after 100 (cmps, no collision): the correction is -dt/rho times the
    gradient of the step's pressure at the predicted positions plus the space-potential term at p_s = 0
    for the receivers of the criterion's roles (the flagged particles before they became unknowns, and
    the unknowns beside them); the term is not zero at the flagged particles."""
    sim = Simulation(builtin_case("hydrostatic"),
                     method_options("cmps", {"free_surface_stabilisation": "virtual-particles", "collision": False}), 0.02)
    part, nf, npr = sim.particles, sim.n_fluid, sim.n_pressure
    for _ in range(100):
        sim.step()
    pos0, vel0 = part.pos.copy(), part.vel.copy()
    lists, _ = sim.cache.get(pos0)
    visc = sim.stages.viscosity.term(pos0, vel0, lists.wide)
    dt = sim.step().dt
    vel_star = vel0.copy()
    vel_star[:nf] += dt * (sim.gravity + visc[:nf])
    pos_star = pos0.copy()
    pos_star[:nf] += dt * vel_star[:nf]
    lists, _ = sim.cache.fresh().get(pos_star)
    flags = sim.classify(pos_star, lists)
    re_n, n0_n = sim.lattice.re_n, sim.lattice.n0_n
    pressure_lists = fk.sublist(pos_star, lists.near, re_n, npr)
    plain = fk.gradient_cmps_corrected(pos_star[:npr], part.p[:npr], pressure_lists, re_n, n0_n)
    receives = fk.space_potential_receivers(pos_star[:npr], flags.role[:npr], pressure_lists, re_n)
    term = fk.space_potential_gradient(pos_star[:npr], part.p[:npr], receives, pressure_lists, re_n, n0_n,
                                       "cmps-corrected", 0.0)
    surface = flags.surface[:nf]
    assert (receives[:nf][surface] == 1).all()
    assert np.abs(term[:nf][surface]).max() > 0.01 * np.abs(plain[:nf]).max()
    expected = vel_star[:nf] - dt / sim.case.rho * (plain + term)[:nf]
    scale = dt / sim.case.rho * np.abs(plain[:nf]).max()
    np.testing.assert_allclose(part.vel[:nf], expected, rtol=0.0, atol=ROUND_OFF * scale)
