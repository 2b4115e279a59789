"""The free-surface criteria (mpsval.method.stages.free_surface): the neighbour-count criterion
(Tanaka & Masunaga 2010) and the particle-distribution (asymmetry) criterion (after Khayyer, Gotoh
& Shao 2009): kernels against their twins, the flat-surface lattice constant by hand, and the
criteria on lattices whose answer is known."""

import math

import numpy as np
import pytest
from stage_cases import L0, block, sheared_block_simulation
from test_kernels import RE_OVER_L0, assert_close

from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import ROLE_DIRICHLET, ROLE_UNKNOWN
from mpsval.method.options import MethodOptions, OptionError

RE = 2.1 * L0


def test_flat_surface_constant_by_hand():
    # catches: a wrong half-space (the surface row left out, or the upper half summed), a missing
    # 1/r or 1/n0. re = 2.1 l0 in 2-D: below the particle (0, -1) at l0 (w = 1.1, unit vector
    # straight down), (+-1, -1) at sqrt(2) l0 (w = 2.1/sqrt(2) - 1, vertical part 1/sqrt(2)) and
    # (0, -2) at 2 l0 (w = 0.05); the surface row's (+-1, 0), (+-2, 0) cancel. n0 = 4 (1.1 + w(sqrt 2)
    # + 0.05) over the full lattice.
    w_diagonal = 2.1 / math.sqrt(2.0) - 1.0
    n0 = 4.0 * (1.1 + w_diagonal + 0.05)
    by_hand = (1.1 + 2.0 * w_diagonal / math.sqrt(2.0) + 0.05) / n0
    assert fk.lattice_surface_asymmetry(2, 2.1) == pytest.approx(by_hand, rel=1e-15)
    with pytest.raises(ValueError, match="dim must be 2 or 3"):
        fk.lattice_surface_asymmetry(1, 2.1)


@pytest.mark.parametrize("dim", [2, 3])
def test_flat_surface_constant_matches_its_twin_and_the_lattice_surface(dim):
    # the twin sums the same O(100) terms in another order; the continuum value of the half-disc
    # (half-ball) mean of the vertical unit component is 1/pi (1/4), which the lattice values
    # approach from below as re grows
    continuum = 1.0 / math.pi if dim == 2 else 0.25
    values = [fk.lattice_surface_asymmetry(dim, re) for re in RE_OVER_L0]
    for re, value in zip(RE_OVER_L0, values, strict=True):
        assert value == pytest.approx(ref.lattice_surface_asymmetry(dim, re), rel=1e-13)
    assert values == sorted(values) and 0.6 * continuum < values[0] and values[-1] < continuum


def test_asymmetry_and_roles_match_their_twins(cloud):
    for re in RE_OVER_L0:
        nbrs = fk.neighbours(cloud["pos"], re)
        n0, _ = fk.reference_lattice(cloud["dim"], re)
        asymmetry = fk.surface_asymmetry(cloud["pos"], nbrs, re, n0)
        assert_close(asymmetry, ref.surface_asymmetry(cloud["pos"], nbrs, re, n0))
        size = np.linalg.norm(asymmetry, axis=1)
        nd = fk.number_density(cloud["pos"], nbrs, re)
        args = (cloud["kind"], nd, n0, 0.97, size, fk.lattice_surface_asymmetry(cloud["dim"], re), 0.5)
        roles = fk.ppe_roles_asymmetric(*args)
        np.testing.assert_array_equal(roles, ref.ppe_roles_asymmetric(*args))
        # the criterion only ever keeps particles in the PPE that the number density flags
        plain = fk.ppe_roles(cloud["kind"], nd, n0, 0.97)
        assert np.all((roles == plain) | ((plain == ROLE_DIRICHLET) & (roles == ROLE_UNKNOWN)))


def block_roles(pos):
    """Roles of fluid particles at pos with n* < 0.97 n0 and the asymmetry criterion at ratio 0.5,
    the plain number-density roles, and |F_i| / |F_flat|."""
    kind = np.zeros(len(pos), dtype=np.int64)
    nbrs = fk.neighbours(pos, RE)
    n0, _ = fk.reference_lattice(2, 2.1, L0)
    nd = fk.number_density(pos, nbrs, RE)
    flat = fk.lattice_surface_asymmetry(2, 2.1)
    asymmetry = fk.surface_asymmetry(pos, nbrs, RE, n0)
    size = np.linalg.norm(asymmetry, axis=1)
    return (fk.ppe_roles_asymmetric(kind, nd, n0, 0.97, size, flat, 0.5), fk.ppe_roles(kind, nd, n0, 0.97),
            asymmetry / flat)


def test_lattice_block_flags_its_surface_rows_only():
    # catches: a sum that does not cancel inside (interior flagged), a wrong sign or scale (the top
    # row's F must be the flat-surface constant itself, pointing down into the fluid), and a
    # criterion that unflags true surface particles. On a 16 x 10 block the top-row particles with
    # complete support in x have exactly the flat-surface neighbourhood; their |F| is |F_flat| up
    # to rounding of ~10 terms. The interior (three rows and columns in from every edge) has
    # F = 0 to rounding. The corners (a convex corner: ratio 1.15, MethodOptions docstring) are
    # flagged too.
    pos = block()
    roles, plain, scaled = block_roles(pos)
    column, row = np.round(pos.T / L0).astype(int)
    top = (row == 9) & (column >= 2) & (column <= 13)
    interior = (column >= 3) & (column <= 12) & (row >= 3) & (row <= 6)
    corners = ((column == 0) | (column == 15)) & ((row == 0) | (row == 9))
    np.testing.assert_allclose(scaled[top, 1], -1.0, rtol=1e-14)
    assert np.abs(scaled[top, 0]).max() <= 1e-14
    assert np.abs(scaled[interior]).max() <= 1e-14
    assert np.all(roles[top] == ROLE_DIRICHLET) and np.all(roles[corners] == ROLE_DIRICHLET)
    assert np.all(roles[interior] == ROLE_UNKNOWN)
    # a corner's neighbours (-1, 0), (-2, 0), (0, -1), (0, -2), (-1, -1) give F along the diagonal:
    # sqrt(2) (1.1 + 0.05 + w(sqrt 2)/sqrt 2) against the flat 1.1 + 0.05 + 2 w(sqrt 2)/sqrt 2
    w_diagonal = 2.1 / math.sqrt(2.0) - 1.0
    corner = math.sqrt(2.0) * (1.15 + w_diagonal / math.sqrt(2.0)) / (1.15 + 2.0 * w_diagonal / math.sqrt(2.0))
    np.testing.assert_allclose(np.linalg.norm(scaled[corners], axis=1), corner, rtol=1e-14)
    # every particle the number density leaves out of the surface stays out
    assert np.all(roles[plain == ROLE_UNKNOWN] == ROLE_UNKNOWN)


def test_sheared_interior_is_kept_by_the_asymmetry_criterion():
    # catches: a criterion that leaves sheared interior particles out of the PPE (the defect of
    # n* < beta n0 alone) or that unflags true surface particles. The lattice sheared by x += 0.3 z
    # and dilated by 2 % (stage_cases.sheared_block_simulation) has n* = 0.934 n0 < 0.97 n0 inside,
    # so number-density flags the interior; an affine map keeps each neighbourhood centrally
    # symmetric, so F_i = 0 to rounding there and the new criterion keeps it in the PPE. The top
    # row keeps |F| near |F_flat| and stays flagged.
    pos = block()
    pos[:, 0] += 0.3 * pos[:, 1]
    pos *= 1.02
    roles, plain, scaled = block_roles(pos)
    column, row = np.round(np.linalg.solve([[1.02, 0.306], [0.0, 1.02]], pos.T / L0)).astype(int)
    interior = (column >= 3) & (column <= 12) & (row >= 3) & (row <= 6)
    top = (row == 9) & (column >= 3) & (column <= 12)
    assert np.all(plain[interior] == ROLE_DIRICHLET), "the lattice must dip below beta n0 for the test to mean anything"
    assert np.abs(scaled[interior]).max() <= 1e-13
    assert np.all(roles[interior] == ROLE_UNKNOWN)
    assert np.all(roles[top] == ROLE_DIRICHLET)


def test_a_particle_without_neighbours_stays_free_surface():
    # catches: a criterion that puts an isolated particle (a splash: n* = 0, F = 0) into the PPE,
    # where its row would have no entries. Two particles 3 l0 apart, beyond re = 2.1 l0.
    pos = np.array([[0.0, 0.0], [3.0 * L0, 0.0]])
    roles, plain, scaled = block_roles(pos)
    assert np.all(scaled == 0.0)
    assert np.all(roles == ROLE_DIRICHLET) and np.all(plain == ROLE_DIRICHLET)


def test_the_step_uses_the_asymmetry_criterion():
    # catches: a step that ignores free_surface = number-density-and-asymmetry. One step of the
    # sheared block at rest (no gravity): the interior stays in the PPE, so far fewer particles are
    # flagged than with n* < beta n0 alone; the edges still are.
    flagged = {}
    for criterion in ("number-density", "number-density-and-asymmetry"):
        sim = sheared_block_simulation(free_surface=criterion, shifting="none")
        flagged[criterion] = sim.step().n_free_surface
    assert 0 < flagged["number-density-and-asymmetry"] < 0.6 * flagged["number-density"]


def test_asymmetry_ratio_option():
    assert MethodOptions().free_surface_asymmetry_ratio == 0.5
    assert MethodOptions(free_surface="number-density-and-asymmetry").free_surface == "number-density-and-asymmetry"
    with pytest.raises(OptionError, match=r"free_surface_asymmetry_ratio = 1\.5 is out of range"):
        MethodOptions(free_surface_asymmetry_ratio=1.5)
    with pytest.raises(ValueError, match="ratio must lie in"):
        fk.ppe_roles_asymmetric(np.zeros(1, dtype=np.int64), np.ones(1), 1.0, 0.97, np.ones(1), 0.3, 0.0)


def test_sheared_interior_is_kept_by_the_count_criterion():
    # catches: a count criterion that does not keep supported particles in the PPE, and one that
    # also unflags true surface particles. A lattice sheared by x += 0.3 z and dilated by 2 % in
    # spacing (what a deforming patch does) has n* = 0.934 n0 < 0.97 n0 in its interior
    # while every interior particle keeps 12-16 neighbours (>= 0.85 N0 = 10.2); a particle of the
    # top row has lost the upper half of them (7-8). The interior is what lies 3 spacings or more
    # from every edge (full support within 2.1 l0).
    pos = block()
    pos[:, 0] += 0.3 * pos[:, 1]
    pos *= 1.02
    kind = np.zeros(len(pos), dtype=np.int64)
    re = 2.1 * L0
    nbrs = fk.neighbours(pos, re)
    n0, _ = fk.reference_lattice(2, 2.1, L0)
    nd = fk.number_density(pos, nbrs, re)
    count = fk.neighbour_count(pos, nbrs, re)
    column, row = np.round(np.linalg.solve([[1.02, 0.306], [0.0, 1.02]], pos.T / L0)).astype(int)
    interior = (column >= 3) & (column <= 12) & (row >= 3) & (row <= 6)
    top = (row == 9) & (column >= 3) & (column <= 12)
    plain = fk.ppe_roles(kind, nd, n0, 0.97)
    assert np.all(plain[interior] == ROLE_DIRICHLET), "the lattice must dip below beta n0 for the test to mean anything"
    counted = fk.ppe_roles_counted(kind, nd, n0, 0.97, count, fk.lattice_neighbour_count(2, 2.1), 0.85)
    assert not np.any(counted[interior] == ROLE_DIRICHLET)
    assert np.all(counted[top] == ROLE_DIRICHLET)


def test_the_step_uses_the_free_surface_option():
    # catches: a step that ignores free_surface (computes the roles with n* < beta n0 whatever the
    # option says). One step of the sheared block: the count criterion leaves only the edges flagged.
    flagged = {}
    for criterion in ("number-density", "number-density-and-count"):
        sim = sheared_block_simulation(free_surface=criterion, shifting="none")
        flagged[criterion] = sim.step().n_free_surface
    assert flagged["number-density-and-count"] < 0.6 * flagged["number-density"]
