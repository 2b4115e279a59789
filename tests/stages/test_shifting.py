"""Lind et al. (2012) shifting with the MPS kernel (mpsval.method.stages.shifting) on lattices whose
answers are known."""

import numpy as np
import pytest
from stage_cases import L0, block, free_block_simulation, sheared_block_simulation

from mpsval.kernels import compiled as fk


def test_concentration_gradient_vanishes_inside_and_points_inwards_at_the_surface():
    # catches: a wrong sign or a missing pair of the concentration gradient. On a uniform lattice
    # the pairs of an interior particle cancel exactly up to rounding (tolerance 1e-12 of the
    # surface value); at the top row it points down, into the fluid, and has no x component at
    # columns whose support is complete in x (mirror symmetry).
    pos = block()
    re = 2.1 * L0
    n0, _ = fk.reference_lattice(2, 2.1, L0)
    grad = fk.concentration_gradient(pos, fk.neighbours(pos, re), re, n0)
    column, row = np.round(pos.T / L0).astype(int)
    interior = (column >= 2) & (column <= 13) & (row >= 2) & (row <= 7)
    top = (row == 9) & (column >= 2) & (column <= 13)
    scale = np.abs(grad[top, 1]).min()
    assert scale > 0.1 / L0
    assert np.abs(grad[interior]).max() <= 1e-12 * scale
    assert np.all(grad[top, 1] < 0.0)
    assert np.abs(grad[top, 0]).max() <= 1e-12 * scale


def test_shifting_keeps_a_uniform_interior_and_moves_the_surface_only_along_itself():
    # catches: a shift that moves particles of a uniform lattice (wrong gradient or sign), a
    # missing free-surface normal removal (the top row would move up, out of the fluid), a missing
    # cap, and a shift that loses or duplicates particles. A block moving uniformly at 1 m/s with
    # dt = 1 ms shifts by A l0 |u| dt |grad C| = 2e-5 m |grad C| l0, far below the cap, which is
    # tested apart at 1000 m/s. Tolerance: rounding of positions of order 0.1 m (1e-15 m).
    sim = free_block_simulation()
    nf = sim.n_fluid
    pos = sim.particles.pos.copy()
    vel = np.zeros_like(pos)
    vel[:nf, 0] = 1.0
    sim.update_diagnostics()
    surface = sim.free_surface.copy()
    before = pos.copy()
    sim.stages.shifting.shift(pos, vel, surface, 1e-3, sim.cache, nf)
    assert pos.shape == before.shape and np.isfinite(pos).all()
    column, row = np.round(before[:, 0] / L0 - 0.5).astype(int), np.round(before[:, 1] / L0 - 0.5).astype(int)
    interior = (column >= 2) & (column <= 13) & (row >= 2) & (row <= 7)
    moved = np.abs(pos - before)
    assert moved[interior].max() <= 1e-15
    top = (row == 9) & (column >= 2) & (column <= 13)
    assert np.all(surface[top])
    assert moved[top, 1].max() <= 1e-15  # the normal component is removed at the surface
    # near the side edges grad C has a tangential part: the shift does move particles there
    assert moved.max() > 1e-9
    fast = vel * 1000.0
    shifted = sim.particles.pos.copy()
    sim.stages.shifting.shift(shifted, fast, surface, 1e-3, sim.cache, nf)
    step = np.sqrt(((shifted - sim.particles.pos) ** 2).sum(axis=1))
    assert step.max() == pytest.approx(0.2 * L0, rel=1e-12)


def test_the_step_applies_the_shift():
    # catches: a step that never applies the shift. One step of the sheared block: a velocity field
    # u = (z, 0) s^-1 makes the shift move particles, by at most the cap.
    end = {}
    for shifting in ("none", "lind"):
        sim = sheared_block_simulation(shifting=shifting)
        sim.particles.vel[:, 0] = sim.particles.pos[:, 1]
        sim.step()
        end[shifting] = sim.particles.pos.copy()
    difference = np.sqrt(((end["lind"] - end["none"]) ** 2).sum(axis=1))
    assert 1e-9 < difference.max() <= 0.2 * L0 * (1.0 + 1e-12)
