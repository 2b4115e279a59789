"""The particle builder in 3-D: the cubic lattice, the kinds, and walls and dummies as deep as the kernel."""

import numpy as np
import pytest
from conftest import lattice_points

from mpsval.cases import Case, build
from mpsval.cases.geometry import Box, Tank, wall_layers
from mpsval.kernels.constants import KIND_DUMMY, KIND_FLUID, KIND_WALL

DX = 0.02
#: a 0.2 x 0.1 x 0.2 m water box in a tank 0.4 m high
TANK = Tank(0.2, 0.4, breadth=0.1)
WATER = Box(0.0, 0.0, 0.0, 0.2, 0.1, 0.2)


@pytest.fixture(scope="module", params=[2.1, 4.0], ids=["re2.1", "re4.0"])
def tank(request):
    re_max = request.param
    case = Case("box", "", (WATER,), DX, 1.0, tank=TANK)
    return re_max, build(case, DX, wall_layers(re_max))


def test_fluid_fills_the_box_on_the_cubic_lattice(tank):
    _, part = tank
    fluid = part.pos[part.kind == KIND_FLUID]
    assert part.dim == 3 and len(fluid) == 10 * 5 * 10
    # centres at (i + 1/2) dx: the outermost half a spacing inside the box's faces
    np.testing.assert_allclose(fluid.min(axis=0), [DX / 2] * 3)
    np.testing.assert_allclose(fluid.max(axis=0), [0.2 - DX / 2, 0.1 - DX / 2, 0.2 - DX / 2])
    np.testing.assert_allclose(np.round(fluid / DX - 0.5), fluid / DX - 0.5, atol=1e-9)


def test_wall_particles_line_the_tank_on_every_side_and_the_bed(tank):
    _, part = tank
    wall = part.pos[part.kind == KIND_WALL]
    below = wall[wall[:, 2] < 0.4 - DX]  # the top rim of the side walls, at z = 0.4 - dx/2, is wall too, as in 2-D
    faces = [np.isclose(below[:, 0], -DX / 2), np.isclose(below[:, 0], 0.2 + DX / 2),
             np.isclose(below[:, 1], -DX / 2), np.isclose(below[:, 1], 0.1 + DX / 2), np.isclose(below[:, 2], -DX / 2)]
    assert np.logical_or.reduce(faces).all(), "a wall particle off the tank's faces"
    # the bed row under the fluid: one wall particle per fluid column
    bed = faces[4] & (below[:, 0] > 0) & (below[:, 0] < 0.2) & (below[:, 1] > 0) & (below[:, 1] < 0.1)
    assert np.count_nonzero(bed) == 10 * 5


def test_every_submerged_fluid_particle_sees_a_full_kernel_support(tank):
    # walls and dummies as deep as the kernel: a fluid particle below the surface by more than re
    # sees every lattice site within re occupied, whether fluid, wall or dummy
    re_max, part = tank
    offsets = lattice_points(3, re_max)[0] * DX
    occupied = {tuple(k) for k in np.round(part.pos / DX - 0.5).astype(int)}
    fluid = part.pos[part.kind == KIND_FLUID]
    submerged = fluid[fluid[:, 2] < 0.2 - re_max * DX]
    assert len(submerged) > 0
    missing = [p for p in submerged for o in offsets if tuple(np.round((p + o) / DX - 0.5).astype(int)) not in occupied]
    assert not missing, f"{len(missing)} support sites empty, first near {missing[0]}"
    # and no solid site deeper than the layers: every dummy is within wall_layers of the fluid's region
    dummy = part.pos[part.kind == KIND_DUMMY]
    depth = np.maximum.reduce([-dummy[:, 0], dummy[:, 0] - 0.2, -dummy[:, 1], dummy[:, 1] - 0.1, -dummy[:, 2],
                               np.zeros(len(dummy))])
    assert depth.max() < wall_layers(re_max) * DX


def test_the_initial_velocity_is_the_3d_linear_field():
    gradient = ((0.0, 1.0, 2.0), (3.0, 0.0, -1.0), (0.5, -2.0, 0.0))
    offset = (0.1, -0.2, 0.3)
    case = Case("box", "", (WATER,), DX, 1.0, tank=TANK, velocity_gradient=gradient, velocity_offset=offset)
    part = build(case, DX, 2)
    fluid = part.kind == KIND_FLUID
    np.testing.assert_allclose(part.vel[fluid], part.pos[fluid] @ np.array(gradient).T + offset, rtol=1e-14, atol=1e-15)
    assert not part.vel[~fluid].any()
