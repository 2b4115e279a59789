"""Lattices and small cases shared by the stage tests: a free lattice block, its sheared form, and a
hydrostatic tank lattice, each with an answer known by construction."""

import numpy as np

from mpsval.cases import Case
from mpsval.cases.geometry import Rectangle
from mpsval.method.options import method_options
from mpsval.method.step import Simulation

L0 = 0.01


def block(columns=16, rows=10) -> np.ndarray:
    """A columns x rows square lattice of spacing L0 with its top row at z = (rows - 1) L0."""
    x, z = np.meshgrid(np.arange(columns) * L0, np.arange(rows) * L0, indexing="ij")
    return np.ascontiguousarray(np.stack([x.ravel(), z.ravel()], axis=1))


#: still water from rest: the options that make it a discrete equilibrium (docs/methods.md, "Body force")
STILL_WATER = {"body_force": "pressure", "wall_pressure": "neumann", "surface_pressure": "half-spacing",
               "gradient": "difference", "compressibility_form": "rate", "density_error_weight": 0.0,
               "ppe_tolerance": 1e-12}

#: the options these tests exercise, on top of cmps-hs
COUNT_SHIFT = {"compressibility": 1e-6, "free_surface": "number-density-and-count", "shifting": "lind"}


def free_block_simulation(method="cmps-hs", **overrides) -> Simulation:
    case = Case(name="free-block", description="a free lattice block, no walls, no gravity",
                fluid=(Rectangle(0.0, 0.0, 16 * L0, 10 * L0),), dx=L0, t_end=1.0, gravity=(0.0, 0.0),
                domain=(-1.0, -1.0, 1.2, 1.2))
    return Simulation(case, method_options(method, {**COUNT_SHIFT, **overrides}), L0)


def sheared_block_simulation(**overrides) -> Simulation:
    """The free block at rest, its lattice sheared by x += 0.3 z and dilated by 2 % (see above)."""
    sim = free_block_simulation(**overrides)
    pos = sim.particles.pos
    pos[:, 0] += 0.3 * pos[:, 1]
    pos *= 1.02
    return sim


def tank_lattice():
    """A 16 x 10 fluid block (kind 0) on 4 solid rows (row 0: wall, rows 1-3 below it: dummy),
    spacing L0, with the hydrostatic pressure rho g (H - z) of a free surface at z = H on every
    particle, H = 10 L0 above the wall row."""
    x, z = np.meshgrid(np.arange(16) * L0, np.arange(-3, 11) * L0, indexing="ij")
    pos = np.ascontiguousarray(np.stack([x.ravel(), z.ravel()], axis=1))
    row = np.round(pos[:, 1] / L0).astype(int)
    kind = np.where(row >= 1, 0, np.where(row == 0, 1, 2)).astype(np.int64)
    p = 1000.0 * 9.81 * (10 * L0 - pos[:, 1])
    return pos, kind, p, row
