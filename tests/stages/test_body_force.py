"""Gravity in the prediction or in the pressure (mpsval.method.stages.body_force), and the pressure of
the free-surface particles (mpsval.method.stages.surface_pressure), with their kernels (mps_body_force)."""

import numpy as np
import pytest
from stage_cases import STILL_WATER as STILL

from mpsval.cases.builtin import builtin_case
from mpsval.kernels import compiled as fk
from mpsval.kernels import twins
from mpsval.kernels.constants import KIND_FLUID, ROLE_DIRICHLET
from mpsval.method.options import OptionError, method_options
from mpsval.method.step import Simulation

RHO, G = 1000.0, 9.81


def test_kernels_agree_with_their_twins():
    # catches: a sign or index error in either kernel, the solids above a particle kept in its
    # normal, and a per-particle gravity read as the same for all
    rng = np.random.default_rng(3)
    pos = rng.random((400, 2))
    nbrs = fk.neighbours(pos, 0.1)
    kind = np.where(rng.random(400) > 0.3, 0, 1).astype(np.int64)
    surface = (rng.random(400) > 0.5).astype(np.int64)
    gravity = np.stack([rng.normal(size=400), -9.81 + rng.normal(size=400)], axis=1)
    for g in (gravity, np.array([0.3, -9.81])):
        np.testing.assert_allclose(fk.pressure_of_zero(pos, g, RHO), twins.pressure_of_zero(pos, g, RHO),
                                   rtol=1e-13, atol=1e-10)
        compiled = fk.surface_pressure(pos, kind, surface, g, RHO, 0.005, nbrs, 0.1)
        np.testing.assert_allclose(compiled, twins.surface_pressure(pos, kind, surface, g, RHO, 0.005, nbrs, 0.1),
                                   rtol=1e-12, atol=1e-9)
        assert np.abs(compiled[surface != 0]).max() > 1.0 and np.all(compiled[surface == 0] == 0.0)


#: the still tanks: the built-in 2-D one at its dx (H/20) and the 3-D box at H/10 (5116 particles), with
#: the number of particles in its top row
TANKS = {"2d": ("hydrostatic", 0.01, 20), "3d": ("hydrostatic-3d", 0.02, 10 * 5)}


def _still_tank(tank="2d", **overrides) -> Simulation:
    name, dx, _ = TANKS[tank]
    return Simulation(builtin_case(name), method_options("cmps-hs", {**STILL, **overrides}), dx)


@pytest.mark.parametrize("tank", TANKS)
def test_a_flat_surface_gets_the_hydrostatic_pressure_of_half_a_spacing_corners_included(tank):
    # catches: a wrong sign or depth, and the solids above the waterline counted in the normal (the
    # wall beside a corner particle then tilts it: p is 14 % low there at H/20). On the lattice
    # every surface particle's normal is vertical, so p = rho g l0/2 to round-off, in 3-D too.
    sim = _still_tank(tank)
    lists, _ = sim.cache.get(sim.particles.pos)
    flags = sim.classify(sim.particles.pos, lists)
    surface = (flags.ppe_role == ROLE_DIRICHLET) & (sim.particles.kind == KIND_FLUID)
    p = sim.stages.surface_pressure.of(sim.particles.pos, sim.particles.kind, surface, sim.gravity, lists.near)
    z, half = sim.particles.pos[:, -1], sim.dx / 2
    assert surface.sum() == TANKS[tank][2] and np.allclose(z[surface], 0.2 - half)
    np.testing.assert_allclose(p[surface], RHO * G * half, rtol=1e-12)
    assert np.all(p[~surface] == 0.0)


@pytest.mark.parametrize("tank", TANKS)
def test_still_water_is_at_rest_from_the_first_step_with_gravity_in_the_pressure(tank):
    # catches: gravity left in the prediction as well (the water falls at g), the Neumann walls given
    # g instead of g - g = 0 (the wall term pushes), a wrong sign of P = -rho g.r at the surface, and
    # the first step of the rate form kept compressible (the water starts at p = 0 and would fall
    # until the pressure builds up). Bounds: the solve's relative residual 1e-12 of a pressure of
    # rho g H gives speeds of 1e-12 rho g H dt/(rho l0) per step, far below 1e-9 m/s over the ten steps;
    # the field is rho g (H - z) to the same residual. With gravity in the prediction the same tank
    # moves at 1e-4 m/s and more after ten steps (the start-up shock).
    sim = _still_tank(tank)
    for _ in range(10):
        sim.step()
    fluid = sim.particles.kind == KIND_FLUID
    z = sim.particles.pos[fluid, -1]
    assert np.abs(sim.particles.vel[fluid]).max() < 1e-9
    np.testing.assert_allclose(sim.particles.p[fluid], RHO * G * (0.2 - z), rtol=0.0, atol=1e-8 * RHO * G * 0.2)
    shocked = _still_tank(tank, body_force="prediction", wall_pressure="neumann")
    for _ in range(10):
        shocked.step()
    assert np.abs(shocked.particles.vel[fluid]).max() > 1e-4


@pytest.mark.parametrize("overrides, field", [({"wall_pressure": "ppe"}, "wall_pressure"),
                                              ({"free_surface_stabilisation": "virtual-particles"},
                                               "free_surface_stabilisation")])
def test_gravity_in_the_pressure_refuses_what_puts_p_0_at_the_atmosphere(overrides, field):
    # catches: a combination that runs with the atmosphere's P pulling the fluid beside the walls or
    # the surface instead of a one-line error naming the field
    with pytest.raises(OptionError, match=f"body_force = 'pressure' needs {field}"):
        method_options("cmps-hs", {**STILL, **overrides})


def test_the_rate_form_of_the_compressibility_keeps_still_water_at_rest():
    # catches: a first step that is not incompressible (it starts from p = 0, a pressure history the
    # water never had, and falls until the pressure builds up) and a rate term measured from p = 0
    # instead of the pressure before the step. alpha = 1e-6 1/Pa is a sound speed of 32 m/s; in the
    # absolute form still water must compress by alpha rho g H = 0.2 % to carry its weight, so from
    # the uncompressed lattice it moves (above 1e-5 m/s within ten steps); in the rate form it is at
    # rest to the bound of the still-water test.
    def fastest_after_ten_steps(form):
        sim = _still_tank(compressibility=1e-6, compressibility_form=form)
        for _ in range(10):
            sim.step()
        return np.abs(sim.particles.vel[sim.particles.kind == KIND_FLUID]).max()

    assert fastest_after_ten_steps("rate") < 1e-9
    assert fastest_after_ten_steps("absolute") > 1e-5


def test_the_interior_density_error_leaves_out_the_supports_the_free_surface_cuts():
    # catches: a mask that is inverted or not applied. On the still lattice the layer below the
    # surface has n* = 0.992 n0 (its support misses the row two spacings above it), so with every
    # particle the density-error term gives it a source at rest; in the interior form the source of
    # still water is zero to the rounding of n* (1e-13 of rho/dt^2). On the lattice compressed by 1 %
    # the interior keeps the whole term and the cut supports get none.
    def source(support, scale):
        sim = _still_tank(density_error_weight=0.2, density_error_support=support)
        pos = sim.particles.pos * scale
        lists, _ = sim.cache.fresh().get(pos)
        flags = sim.classify(pos, lists)
        cut = fk.space_potential_receivers(pos, flags.role, lists.near, sim.lattice.re_n) != 0
        fluid = sim.particles.kind == KIND_FLUID  # the solids of Neumann walls have no PPE row
        return sim.source(pos, sim.particles.vel, lists, flags, None, 1e-3)[fluid], cut[fluid]

    rounding = 1e-13 * RHO / 1e-3**2
    still_all, cut = source("all", 1.0)
    still_interior, _ = source("interior", 1.0)
    assert np.abs(still_all[cut]).max() > 1e3 * rounding
    assert np.abs(still_interior).max() <= rounding
    squeezed_all, cut = source("all", 0.99)
    squeezed_interior, _ = source("interior", 0.99)
    inside = ~cut & (np.abs(squeezed_all) > rounding)
    assert inside.sum() > 100
    np.testing.assert_array_equal(squeezed_interior[inside], squeezed_all[inside])
    assert np.abs(squeezed_interior[cut]).max() <= rounding
