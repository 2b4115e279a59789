"""The pressure of the solids (mpsval.method.stages.walls): PPE walls as in the paper's codes, and the
Neumann condition dp/dn = rho g.n with the solids out of the PPE."""

import numpy as np
from stage_cases import COUNT_SHIFT, L0, tank_lattice

from mpsval.kernels import compiled as fk
from mpsval.method.options import method_options
from mpsval.method.step import Simulation


def test_neumann_walls_are_exact_for_hydrostatics():
    # catches: a wrong sign or scale of the known wall term, solids left in the matrix, and an
    # extrapolation that is not exact for a hydrostatic field. With solids out of the PPE, the
    # Eq. 6 rows of the fluid (matrix times the fluid pressure, plus the Dirichlet part, plus the
    # known wall term) must equal the Eq. 6 Laplacian of the hydrostatic field over all particles,
    # and the extrapolated solid pressure must be rho g (H - z) itself wherever a fluid particle
    # lies within re. Tolerance: rounding of
    # sums of O(30) terms of size rho g H scale / l0^2 (1e-12 relative).
    pos, kind, p, row = tank_lattice()
    gravity = np.array([0.0, -9.81])
    re = 4.0 * L0
    nbrs = fk.neighbours(pos, re)
    n0, lam = fk.reference_lattice(2, 4.0, L0)
    role = np.where(kind == 0, 0, 2).astype(np.int64)
    role[row == 10] = 1  # the surface row carries its (hydrostatic) pressure as Dirichlet values
    matrix, dirichlet = fk.laplacian_matrix(pos, role, p, nbrs, re, n0, lam)
    unknown = role == 0
    term = fk.neumann_wall_term(pos, kind, gravity, 1000.0, nbrs, re, n0, lam)
    rows = matrix @ p[unknown] + dirichlet + term[unknown]
    full = fk.laplacian(pos, p, nbrs, re, n0, lam)[unknown]
    scale = 2.0 * 2 / (n0 * lam) * n0 * 1000.0 * 9.81 * L0
    assert np.abs(term[unknown]).max() > 0.1 * scale  # the wall term is not trivially zero
    assert np.abs(rows - full).max() <= 1e-12 * scale
    assert np.all(term[kind != 0] == 0.0)
    solid = fk.solid_pressure(pos, np.where(kind == 0, p, 0.0), kind, gravity, 1000.0, nbrs, re)
    reached = row >= -2  # the lowest dummy row lies 4 l0 = re below the fluid: no fluid neighbour, p = 0
    np.testing.assert_allclose(solid[reached], p[reached], rtol=1e-12, atol=1e-12 * p.max())
    assert np.all(solid[~reached] == 0.0)


def test_the_step_uses_the_wall_pressure_option():
    # catches: a step that ignores wall_pressure = neumann (walls left in the PPE, solids without
    # pressure in the gradient). One step from rest of the built-in tank: with neumann no wall
    # particle is a PPE unknown and every solid particle next to the fluid carries the
    # extrapolated pressure; with ppe the dummies carry none.
    from mpsval.cases.builtin import builtin_case
    from mpsval.kernels.constants import KIND_DUMMY, KIND_FLUID

    case = builtin_case("hydrostatic")
    for wall_pressure in ("ppe", "neumann"):
        sim = Simulation(case, method_options("cmps-hs", {**COUNT_SHIFT, "wall_pressure": wall_pressure}), case.dx)
        stats = sim.step()
        fluid = sim.particles.kind == KIND_FLUID
        dummies = sim.particles.kind == KIND_DUMMY
        if wall_pressure == "ppe":
            assert stats.n_unknown > np.count_nonzero(fluid) - stats.n_free_surface
            assert np.all(sim.particles.p[dummies] == 0.0)
        else:
            assert stats.n_unknown == np.count_nonzero(fluid) - stats.n_free_surface
            assert np.count_nonzero(sim.particles.p[dummies] > 0.0) > 0.3 * np.count_nonzero(dummies)
