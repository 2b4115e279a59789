"""Walls with prescribed motion: the [wall.motion] table of a case file, the kinematics
of each motion type, the solver placing the wall's particles, no fluid particle getting behind a
pushing piston, the momentum the piston gives the fluid, and a bitwise resume of a moving-wall run."""

import functools
import math
import textwrap
import tomllib

import numpy as np
import pytest
from test_kernels import assert_close
from test_run_archive import failing_step

from mpsval.cases import build
from mpsval.cases.motion import Piston, Sinusoidal, Table
from mpsval.cases.schema import CaseFileError, case_to_toml, parse_case
from mpsval.cli import main
from mpsval.io import run_archive as ra
from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import KIND_FLUID, KIND_WALL
from mpsval.method.neighbours import NeighbourCache
from mpsval.method.options import method_options
from mpsval.method.step import Simulation

# --- case file -------------------------------------------------------------------------------

SINUSOIDAL = {"type": "sinusoidal", "amplitude": [0.01, 0.002], "period": 0.5, "phase": 0.3, "ramp": 0.25}
PISTON = {"type": "piston", "stroke": 0.02, "duration": 0.2, "direction": [3.0, 4.0], "start": 0.05}
TABLE = {"type": "table", "time": [0.0, 0.1, 0.3], "displacement": [[0.0, 0.0], [0.004, 0.0], [0.01, -0.002]]}


SINUSOIDAL_3D = SINUSOIDAL | {"amplitude": [0.01, 0.003, 0.002]}
PISTON_3D = PISTON | {"direction": [3.0, 1.0, 4.0]}
TABLE_3D = TABLE | {"displacement": [[0.0, 0.0, 0.0], [0.004, 0.001, 0.0], [0.01, -0.002, -0.002]]}


def tank_case(motion, **wall):
    """A tank with a fluid block and one wall block (a paddle) carrying ``motion``."""
    paddle = {"type": "rectangle", "x0": 0.02, "z0": 0.0, "x1": 0.06, "z1": 0.2} | wall
    if motion is not None:
        paddle["motion"] = motion
    return {"name": "paddle", "dx": 0.01, "t_end": 0.1, "tank": {"width": 0.4, "height": 0.3},
            "fluid": [{"type": "rectangle", "x0": 0.1, "z0": 0.0, "x1": 0.3, "z1": 0.1}], "wall": [paddle]}


def tank_case_3d(motion):
    """tank_case in 3-D: the tank 0.1 m broad, the paddle and the fluid boxes across it, at dx = 0.02."""
    paddle = {"type": "box", "x0": 0.02, "y0": 0.0, "z0": 0.0, "x1": 0.06, "y1": 0.1, "z1": 0.2, "motion": motion}
    return {"name": "paddle-3d", "dim": 3, "dx": 0.02, "t_end": 0.1, "tank": {"width": 0.4, "breadth": 0.1, "height": 0.3},
            "fluid": [{"type": "box", "x0": 0.1, "y0": 0.0, "z0": 0.0, "x1": 0.3, "y1": 0.1, "z1": 0.1}], "wall": [paddle]}


@pytest.mark.parametrize("table, expected", [
    (SINUSOIDAL, Sinusoidal((0.01, 0.002), 0.5, 0.3, 0.25)),
    ({"type": "sinusoidal", "amplitude": [0.01, 0.0], "period": 1.0}, Sinusoidal((0.01, 0.0), 1.0, 0.0, 0.0)),
    (PISTON, Piston(0.02, 0.2, (3.0, 4.0), 0.05)),
    ({"type": "piston", "stroke": 0.02, "duration": 0.2, "direction": [1, 0]}, Piston(0.02, 0.2, (1.0, 0.0), 0.0)),
    (TABLE, Table((0.0, 0.1, 0.3), ((0.0, 0.0), (0.004, 0.0), (0.01, -0.002)))),
], ids=["sinusoidal", "sinusoidal-defaults", "piston", "piston-defaults", "table"])
def test_each_motion_type_parses(table, expected):
    assert parse_case(tank_case(table)).wall_motion == (expected,)


BAD_MOTIONS = {
    "unknown type": ({"type": "spring"}, "wall[0].motion.type = 'spring'; allowed: sinusoidal, piston, table"),
    "not a table": ("sinusoidal", "wall[0].motion must be a table"),
    "misspelt key": (SINUSOIDAL | {"perod": 1.0}, "unknown key 'perod' in wall[0].motion (did you mean 'period'?)"),
    "missing period": ({"type": "sinusoidal", "amplitude": [0.01, 0.0]}, "wall[0].motion.period is required"),
    "zero period": (SINUSOIDAL | {"period": 0.0}, "wall[0].motion.period = 0 is out of range; allowed wall[0].motion.period > 0"),
    "amplitude of 3": (SINUSOIDAL | {"amplitude": [0.01, 0.0, 0.0]}, "wall[0].motion.amplitude must be a list of 2 numbers"),
    "NaN phase": (SINUSOIDAL | {"phase": math.nan}, "wall[0].motion.phase must be a finite number"),
    "negative ramp": (SINUSOIDAL | {"ramp": -1.0}, "wall[0].motion.ramp = -1 is out of range; allowed wall[0].motion.ramp >= 0"),
    "zero direction": (PISTON | {"direction": [0.0, 0.0]}, "wall[0].motion.direction = [0.0, 0.0] must be a non-zero vector"),
    "zero duration": (PISTON | {"duration": 0.0}, "wall[0].motion.duration = 0 is out of range"),
    "negative start": (PISTON | {"start": -0.1}, "wall[0].motion.start = -0.1 is out of range; allowed wall[0].motion.start >= 0"),
    "stroke as text": (PISTON | {"stroke": "long"}, "wall[0].motion.stroke must be a number"),
    "missing stroke": ({k: v for k, v in PISTON.items() if k != "stroke"}, "wall[0].motion.stroke is required"),
    "one time": (TABLE | {"time": [0.0], "displacement": [[0.0, 0.0]]}, "wall[0].motion.time must be a list of at least 2"),
    "late start": (TABLE | {"time": [0.05, 0.1, 0.3]}, "wall[0].motion.time[0] = 0.05; the series must start at time 0"),
    "decreasing time": (TABLE | {"time": [0.0, 0.3, 0.2]},
                        "wall[0].motion.time must be strictly increasing; time[2] = 0.2 <= time[1] = 0.3"),
    "repeated time": (TABLE | {"time": [0.0, 0.1, 0.1]}, "time[2] = 0.1 <= time[1] = 0.1"),
    "short displacement": (TABLE | {"displacement": [[0.0, 0.0], [0.004, 0.0]]},
                           "wall[0].motion.displacement holds 2 rows, wall[0].motion.time 3"),
    "displaced start": (TABLE | {"displacement": [[0.001, 0.0], [0.004, 0.0], [0.01, 0.0]]},
                        "wall[0].motion.displacement[0] = [0.001, 0.0] must be [0, 0]"),
    "row of 1": (TABLE | {"displacement": [[0.0, 0.0], [0.004], [0.01, 0.0]]},
                 "wall[0].motion.displacement[1] must be a list of 2 numbers"),
    "infinite row": (TABLE | {"displacement": [[0.0, 0.0], [math.inf, 0.0], [0.01, 0.0]]},
                     "wall[0].motion.displacement[1][0] must be a finite number"),
}


@pytest.mark.parametrize("label", sorted(BAD_MOTIONS))
def test_bad_motion_field_is_refused_naming_it(label):
    table, message = BAD_MOTIONS[label]
    with pytest.raises(CaseFileError) as caught:
        parse_case(tank_case(table))
    assert message in str(caught.value)


def test_misspelt_motion_key_of_a_wall_is_suggested_and_fluid_cannot_move():
    case = tank_case(None)
    case["wall"][0]["moton"] = PISTON
    with pytest.raises(CaseFileError, match=r"unknown key 'moton' in wall\[0\] \(did you mean 'motion'\?\)"):
        parse_case(case)
    case = tank_case(None)
    case["fluid"][0]["motion"] = PISTON
    with pytest.raises(CaseFileError, match=r"unknown key 'motion' in fluid\[0\]"):
        parse_case(case)


def test_moving_wall_must_not_overlap_another_solid():
    with pytest.raises(CaseFileError, match=r"wall\[0\] has a motion and overlaps the tank's walls"):
        parse_case(tank_case(PISTON, z0=-0.05))
    case = tank_case(PISTON)
    case["wall"].append({"type": "rectangle", "x0": 0.0, "z0": 0.0, "x1": 0.03, "z1": 0.1})
    with pytest.raises(CaseFileError, match=r"wall\[0\] has a motion and overlaps wall\[1\]"):
        parse_case(case)
    # a fixed wall may overlap the tank, as before
    assert parse_case(tank_case(None, z0=-0.05)).wall_motion == (None,)


@pytest.mark.parametrize("motion", [SINUSOIDAL, PISTON, TABLE], ids=["sinusoidal", "piston", "table"])
def test_motion_round_trips_through_the_case_writer(motion):
    data = tank_case(motion)
    data["wall"].append({"type": "rectangle", "x0": 0.32, "z0": 0.0, "x1": 0.36, "z1": 0.05})  # a fixed one after it
    case = parse_case(data)
    text = case_to_toml(case)
    again = parse_case(tomllib.loads(text))
    assert again == case and again.wall_motion[1] is None
    assert case_to_toml(again) == text  # what a resume hashes


# --- kinematics ------------------------------------------------------------------------------

MOTIONS = [Sinusoidal((0.01, 0.002), 0.5, 0.3, 0.25), Sinusoidal((0.01, -0.003), 0.4, 1.1, 0.0),
           Piston(0.02, 0.2, (3.0, 4.0), 0.05), Table((0.0, 0.1, 0.3), ((0.0, 0.0), (0.004, 0.0), (0.01, -0.002)))]


@pytest.mark.parametrize("motion", MOTIONS, ids=["sinusoidal-ramped", "sinusoidal", "piston", "table"])
def test_velocity_and_acceleration_are_the_derivatives_of_the_displacement(motion):
    # central differences of step h have error h^2/6 d''' ~ 1e-10 relative here; points away from
    # the kinks (the ramp's end, the piston's ends, the table's last time)
    h = 1e-5
    for t in np.linspace(0.013, 0.47, 23):
        _, v, a = motion.kinematics(t)
        before, after = motion.kinematics(t - h), motion.kinematics(t + h)
        scale_v = np.abs(v).max() + 1e-3
        np.testing.assert_allclose((after[0] - before[0]) / (2 * h), v, atol=1e-6 * scale_v)
        np.testing.assert_allclose((after[1] - before[1]) / (2 * h), a, atol=1e-5 * (np.abs(a).max() + 1.0))
    np.testing.assert_array_equal(motion.kinematics(0.0)[0], [0.0, 0.0])


def test_sinusoidal_known_values():
    motion = Sinusoidal((0.01, 0.002), 0.4, 0.0, 0.0)
    d, v, a = motion.kinematics(0.1)  # a quarter period
    np.testing.assert_allclose(d, [0.01, 0.002], rtol=1e-14)
    np.testing.assert_allclose(v, [0.0, 0.0], atol=1e-16)
    np.testing.assert_allclose(a, -(2 * math.pi / 0.4) ** 2 * np.array([0.01, 0.002]), rtol=1e-14)
    np.testing.assert_allclose(motion.kinematics(0.0)[1], 2 * math.pi / 0.4 * np.array([0.01, 0.002]), rtol=1e-14)
    # phase: d(t) = A (sin(wt + phi) - sin phi)
    shifted = Sinusoidal((0.01, 0.0), 0.4, 0.5, 0.0)
    np.testing.assert_allclose(shifted.kinematics(0.1)[0][0], 0.01 * (math.cos(0.5) - math.sin(0.5)), rtol=1e-14)
    # ramp: starts at rest, r(t_r/2) = 1/2, and the plain motion from t_r on
    ramped = Sinusoidal((0.01, 0.002), 0.4, 0.0, 0.2)
    np.testing.assert_array_equal(ramped.kinematics(0.0)[1], [0.0, 0.0])
    np.testing.assert_allclose(ramped.kinematics(0.1)[0], 0.5 * motion.kinematics(0.1)[0], rtol=1e-14)
    for t in (0.2, 0.33):
        for got, plain in zip(ramped.kinematics(t), motion.kinematics(t), strict=True):
            np.testing.assert_allclose(got, plain, rtol=1e-14, atol=1e-18)


def test_piston_strokes_once_along_its_unit_direction():
    motion = Piston(0.02, 0.2, (3.0, 4.0), 0.05)
    unit = np.array([0.6, 0.8])
    for t in (0.0, 0.05):
        for value in motion.kinematics(t):
            np.testing.assert_array_equal(value, [0.0, 0.0])
    np.testing.assert_allclose(motion.kinematics(0.15)[0], 0.01 * unit, rtol=1e-14)  # half the stroke at mid-time
    np.testing.assert_allclose(motion.kinematics(0.15)[1], 2 * 0.02 / 0.2 * unit, rtol=1e-14)  # peak speed 2 S/t_d
    end = motion.kinematics(0.25)
    np.testing.assert_allclose(end[0], 0.02 * unit, rtol=1e-14)
    np.testing.assert_allclose(end[1], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(end[2], [0.0, 0.0], atol=1e-12)
    later = motion.kinematics(0.4)
    np.testing.assert_array_equal(later[0], 0.02 * unit)
    np.testing.assert_array_equal(later[1], [0.0, 0.0])
    stroke = np.array([motion.kinematics(t)[0] @ unit for t in np.linspace(0.0, 0.3, 61)])
    assert np.all(np.diff(stroke) >= 0.0)


def test_table_passes_through_its_points_with_zero_end_velocities():
    motion = Table((0.0, 0.1, 0.3), ((0.0, 0.0), (0.004, 0.0), (0.01, -0.002)))
    for t, row in zip(motion.time, motion.displacement, strict=True):
        np.testing.assert_allclose(motion.kinematics(t)[0], row, atol=1e-17)
    np.testing.assert_allclose(motion.kinematics(0.0)[1], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(motion.kinematics(0.3 - 1e-9)[1], [0.0, 0.0], atol=1e-9)
    for t in (0.3, 0.5):
        d, v, _ = motion.kinematics(t)
        np.testing.assert_array_equal(d, [0.01, -0.002])
        np.testing.assert_array_equal(v, [0.0, 0.0])
    # the clamped spline of two points is the cubic step 3x^2 - 2x^3
    step = Table((0.0, 2.0), ((0.0, 0.0), (1.0, -2.0)))
    np.testing.assert_allclose(step.kinematics(0.5)[0], (3 * 0.25**2 - 2 * 0.25**3) * np.array([1.0, -2.0]), rtol=1e-14)


# --- particles and the solver ----------------------------------------------------------------

def test_a_moving_block_is_layered_on_its_own_and_marked():
    case = parse_case(tank_case(PISTON))
    fixed = parse_case(tank_case(None))
    part, still = build(case, 0.01, 3), build(fixed, 0.01, 3)
    block = part.moving_block
    assert set(np.unique(block)) == {-1, 0}
    paddle = block == 0
    # the paddle is 4 x 20 sites: its outer ring is wall, the next ring dummy, nothing is dropped
    assert np.count_nonzero(paddle) == 4 * 20
    assert np.count_nonzero(paddle & (part.kind == KIND_WALL)) == 2 * (4 + 20) - 4
    # layered alone, the moving paddle has a wall particle at every site of its bottom row (it may
    # slide along the tank bottom), and the tank bottom under it keeps its wall layer; a fixed
    # paddle merges with the tank: both rows hold dummies in the middle
    for particles, expected in ((part, 4), (still, 2)):
        in_paddle = (particles.pos[:, 0] > 0.02) & (particles.pos[:, 0] < 0.06)
        for z in (0.005, -0.005):
            row = in_paddle & (particles.pos[:, 1] == z) & (particles.kind == KIND_WALL)
            assert np.count_nonzero(row) == expected, (expected, z)
    # kinds stay ordered fluid, wall, dummy, and the fluid is the same
    assert np.all(np.diff(part.kind) >= 0)
    assert part.n_fluid == still.n_fluid


def test_neighbour_cache_rebuilds_when_only_a_wall_moves():
    case = parse_case(tank_case(PISTON))
    part = build(case, 0.01, 3)
    cache = NeighbourCache(0.04, 0.021, 0.01, part.n_pressure, part.n_fluid)
    cache.get(part.pos)
    moved = part.pos.copy()
    moved[part.moving_block == 0, 0] += 0.4 * 0.01
    assert not cache.get(moved)[1]
    moved[part.moving_block == 0, 0] += 0.2 * 0.01  # 0.6 skin: past half of it
    assert cache.get(moved)[1]


@pytest.mark.parametrize("make, motion", [(tank_case, SINUSOIDAL), (tank_case, PISTON), (tank_case, TABLE),
                                          (tank_case_3d, SINUSOIDAL_3D), (tank_case_3d, PISTON_3D),
                                          (tank_case_3d, TABLE_3D)],
                         ids=["sinusoidal", "piston", "table", "sinusoidal-3d", "piston-3d", "table-3d"])
def test_step_places_the_moving_solids_at_the_end_of_the_step(make, motion, monkeypatch):
    case = parse_case(make(motion | ({"start": 0.0} if motion["type"] == "piston" else {})))
    sim = Simulation(case, method_options("cmps-hs"), case.dx)
    part = sim.particles
    moving = part.moving_block == 0
    origin = part.pos[moving].copy()
    fixed_solids = (part.kind != KIND_FLUID) & ~moving
    fixed_pos = part.pos[fixed_solids].copy()
    kinematics = case.wall_motion[0].kinematics
    np.testing.assert_array_equal(part.vel[moving], np.broadcast_to(kinematics(0.0)[1], origin.shape))
    recorded = {}
    original = fk.number_density

    def number_density(pos, nbrs, re):  # the step's one call, after the prediction: where the PPE sees the wall
        recorded["pos"] = pos[moving].copy()
        return original(pos, nbrs, re)

    monkeypatch.setattr(fk, "number_density", number_density)
    for _ in range(3):
        sim.step()
        d, v, _ = kinematics(sim.time)
        np.testing.assert_array_equal(part.pos[moving], origin + d)
        np.testing.assert_array_equal(part.vel[moving], np.broadcast_to(v, origin.shape))
        np.testing.assert_array_equal(recorded["pos"], origin + d)
    assert np.abs(part.pos[moving] - origin).max() > 0.0
    np.testing.assert_array_equal(part.pos[fixed_solids], fixed_pos)
    assert not part.vel[fixed_solids].any()
    # the effective gravity of the Neumann wall condition: g - d'' on the block, g elsewhere
    field = sim.solid_gravity(0.07)
    np.testing.assert_array_equal(field[moving], np.broadcast_to(sim.gravity - kinematics(0.07)[2], origin.shape))
    np.testing.assert_array_equal(field[~moving], np.broadcast_to(sim.gravity, field[~moving].shape))


def test_courant_limit_sees_the_speed_of_a_moving_wall():
    case = parse_case(tank_case(SINUSOIDAL | {"ramp": 0.0}) | {"gravity": False})
    sim = Simulation(case, method_options("cmps-hs"), case.dx)
    speed = np.hypot(*case.wall_motion[0].kinematics(0.0)[1])  # the fluid is at rest
    assert sim.time_step_limits()["courant"] == pytest.approx(sim.options.courant * case.dx / speed, rel=1e-14)


def test_collision_with_a_moving_wall_uses_the_relative_velocity():
    # a fluid particle at rest, a wall particle 0.5 l0 from it (inside the collision distance)
    # closing in at speed V: the fluid particle leaves at (1 + e) V, as off a wall of infinite mass;
    # moving along with the wall it gets nothing
    pos = np.array([[0.0, 0.0], [0.5, 0.0]])
    kind = np.array([KIND_FLUID, KIND_WALL], dtype=np.int64)
    nbrs = fk.neighbours(pos, 1.0)
    for kernel in (fk.collision, ref.collision):
        wall_closing = np.array([[0.0, 0.0], [-2.0, 0.0]])
        np.testing.assert_allclose(kernel(pos, wall_closing, kind, nbrs, 0.8, 0.2)[0], [-1.2 * 2.0, 0.0], rtol=1e-15)
        together = np.array([[-2.0, 0.0], [-2.0, 0.0]])
        np.testing.assert_array_equal(kernel(pos, together, kind, nbrs, 0.8, 0.2)[0], [0.0, 0.0])


def test_neumann_walls_get_the_effective_gravity_of_the_moving_block(monkeypatch):
    case = parse_case(tank_case(SINUSOIDAL | {"ramp": 0.0}))
    sim = Simulation(case, method_options("cmps-hs", {"wall_pressure": "neumann"}), case.dx)
    moving = sim.particles.moving_block == 0
    seen = []
    for name in ("neumann_wall_term", "solid_pressure"):
        kernel = getattr(fk, name)

        def spy(*args, kernel=kernel, name=name):
            seen.append((name, np.array(args[3] if name == "solid_pressure" else args[2])))
            return kernel(*args)
        monkeypatch.setattr(fk, name, spy)
    sim.step()
    assert [name for name, _ in seen] == ["neumann_wall_term", "solid_pressure"]
    expected = sim.gravity - case.wall_motion[0].kinematics(sim.time)[2]
    assert np.abs(expected - sim.gravity).max() > 0.1  # the wall accelerates
    for _, gravity in seen:
        np.testing.assert_array_equal(gravity[moving], np.broadcast_to(expected, gravity[moving].shape))
        np.testing.assert_array_equal(gravity[~moving], np.broadcast_to(sim.gravity, gravity[~moving].shape))


@pytest.mark.parametrize("name", ["neumann_wall_term", "neumann_wall_term_hl", "solid_pressure"])
def test_neumann_kernels_with_a_gravity_per_particle_match_their_twins(cloud, name):
    pos, kind, dim = cloud["pos"], cloud["kind"], cloud["dim"]
    nbrs = fk.neighbours(pos, 3.1)
    gravity = np.random.default_rng(3).normal(size=(len(pos), dim)) * 5.0
    tail = {"neumann_wall_term": (1000.0, nbrs, 3.1, 1.7, 1.3), "neumann_wall_term_hl": (1000.0, nbrs, 3.1, 0.4),
            "solid_pressure": (1000.0, nbrs, 3.1)}[name]
    head = (pos, cloud["p"], kind) if name == "solid_pressure" else (pos, kind)
    args = (*head, gravity, *tail)
    assert_close(getattr(fk, name)(*args), getattr(ref, name)(*args))
    # one vector for every particle is the same as that vector repeated
    uniform = (*head, gravity[0], *tail)
    repeated = (*head, np.ascontiguousarray(np.broadcast_to(gravity[0], gravity.shape)), *tail)
    np.testing.assert_array_equal(getattr(fk, name)(*uniform), getattr(fk, name)(*repeated))


# --- a piston pushing a column of water along a channel ---------------------------------------

#: no gravity, no viscosity: a 0.1 x 0.1 m column between two fixed walls (the channel, z < 0
#: and z > 0.1) pushed at x = 0 by a piston of stroke 0.02 m over 0.2 s (peak speed 0.2 m/s at
#: 0.1 s); the far end x = 0.1 is a free surface. Incompressible, the column moves with the
#: piston while it accelerates; when the piston slows it cannot pull (p >= 0) and the fluid coasts.
STROKE, DURATION, PEAK_SPEED, L0 = 0.02, 0.2, 0.2, 0.005
#: a preset with a Mach number (the new preset, 0.077) has c = U/Ma = 2.6 m/s against the piston's
#: peak speed, and the 0.1 m column is then not incompressible over the stroke (P off M U by 56 % of
#: M U_max, measured at dt = 1 ms); the incompressible limit checked here runs at its former 1e-6
#: 1/Pa (c = 32 m/s)
DIMENSIONAL_COMPRESSIBILITY = {"compressibility_mach": 0.0, "compressibility": 1e-6}
CHANNEL = {"name": "piston-channel", "dx": L0, "t_end": DURATION, "gravity": False, "nu": 0.0,
           "domain": [-0.1, -0.1, 0.4, 0.2],
           "fluid": [{"type": "rectangle", "x0": 0.0, "z0": 0.0, "x1": 0.1, "z1": 0.1}],
           "wall": [{"type": "rectangle", "x0": -0.06, "z0": -0.03, "x1": 0.3, "z1": 0.0},
                    {"type": "rectangle", "x0": -0.06, "z0": 0.1, "x1": 0.3, "z1": 0.13},
                    {"type": "rectangle", "x0": -0.03, "z0": 0.0, "x1": 0.0, "z1": 0.1,
                     "motion": {"type": "piston", "stroke": STROKE, "duration": DURATION, "direction": [1.0, 0.0]}}]}


def push(method):
    """Runs the channel to the end of the stroke; per step: time, the least x - face(t) over the
    fluid (face(t) = d_x(t), the piston's face), the fluid's fastest speed, its x-momentum P, and the x-impulses
    summed from the start that the fluid received from the pressure-gradient pair forces of the
    piston's particles and of the other solids (with the pair form of gradient = cmps-corrected,
    -(m/rho) (D/n0) (p_i + p_j) w_ij r_ij/r_ij^2 on fluid i from solid j) and from the collision
    model (the fluid's velocity change in it: its fluid pairs cancel)."""
    case = parse_case(CHANNEL)
    options = method_options(method)
    if options.compressibility_mach > 0.0:
        options = method_options(options, DIMENSIONAL_COMPRESSIBILITY)
    sim = Simulation(case, options, case.dx)
    part, nf = sim.particles, sim.n_fluid
    assert sim.options.gradient == "cmps-corrected"
    mass = case.rho * L0**2
    piston = part.moving_block == 0
    force = {}
    gradient, collide = sim.pressure_gradient, sim.stages.collision.collide

    def recording_gradient(pos, p, nbrs, role):
        i, j, rij, r = ref._pairs(pos, nbrs, sim.lattice.re_n)
        keep = (part.kind[i] == KIND_FLUID) & (part.kind[j] != KIND_FLUID)
        pair = -mass / case.rho * sim.dim / sim.lattice.n0_n * ((p[i] + p[j]) * ref.weight(r, sim.lattice.re_n) / r**2 * rij[:, 0])[keep]
        force["piston"] = pair[piston[j[keep]]].sum()
        force["other"] = pair[~piston[j[keep]]].sum()
        return gradient(pos, p, nbrs, role)

    def recording_collide(pos, vel, kind, nbrs, dt, n_fluid):
        before = vel[:nf, 0].sum()
        collide(pos, vel, kind, nbrs, dt, n_fluid)
        force["collision"] = mass * (vel[:nf, 0].sum() - before) / dt

    sim.pressure_gradient, sim.stages.collision.collide = recording_gradient, recording_collide
    impulse = {"piston": 0.0, "other": 0.0, "collision": 0.0}
    rows = []
    while not sim.finished(DURATION):
        force.clear()
        stats = sim.step()
        for key in impulse:
            impulse[key] += stats.dt * force.get(key, 0.0)
        face = case.wall_motion[2].kinematics(sim.time)[0][0]
        rows.append((sim.time, (part.pos[:nf, 0] - face).min(), np.sqrt((part.vel[:nf] ** 2).sum(axis=1)).max(),
                     mass * part.vel[:nf, 0].sum(), impulse["piston"], impulse["other"], impulse["collision"]))
    names = ("time", "margin", "fastest", "momentum", "piston", "other", "collision")
    return dict(zip(names, np.array(rows).T, strict=True)) | {"mass": mass * nf, "collision_model": sim.options.collision}


#: each method's run, once for the module
pushed = functools.cache(push)


@pytest.mark.parametrize("method", ["cmps-hs", "cmps-hs-hl-wc-asym-vp-shift"])
def test_no_fluid_particle_gets_behind_the_piston(method):
    run = pushed(method)
    assert run["collision_model"] == (method == "cmps-hs")  # on and off
    # At rest the fluid centres lie l0/2 in front of the face and the wall particles' centres l0/2
    # behind it; a fluid centre behind the face would be nearer than l0/2 to the wall layer.
    # Measured at the default step (wall_acceleration, 2.0 ms): the fluid stays at least 0.418 l0 (the
    # new preset) and 0.413 l0 (cmps-hs) in front of it (0.41 and 0.44 l0 at the former 1 ms).
    assert run["margin"].min() > 0.0


@pytest.mark.parametrize("method", ["cmps-hs", "cmps-hs-hl-wc-asym-vp-shift"])
def test_the_default_step_keeps_the_fluid_at_the_pistons_speed(method):
    # Without gravity nothing but the wall-acceleration limit holds dt below the 5 ms of 0.01 H/U
    # while the piston speeds up; without it both presets blew up at 0.07 s (a fluid particle at 56
    # and 50 U_max) and cmps-hs lost fluid particles from 0.195 s. Measured at the default step: the
    # fastest fluid particle (by the corners, where piston and channel wall meet) at 1.26 U_max for
    # both (1.25 and 1.28 at 1 ms).
    run = pushed(method)
    assert run["fastest"].max() <= 1.5 * PEAK_SPEED


@pytest.mark.parametrize("method", ["cmps-hs", "cmps-hs-hl-wc-asym-vp-shift"])
def test_fluid_momentum_follows_the_piston_while_it_accelerates(method):
    run = pushed(method)
    time, momentum, mass = run["time"], run["momentum"], run["mass"]
    accelerating = time <= 0.5 * DURATION + 1e-12
    # P grows monotonically while the piston speeds up
    assert np.all(np.diff(momentum[accelerating]) >= 0.0)
    # incompressible limit: P = M U(t); measured at the default step (2.0 ms) at most 3.4 % (cmps-hs)
    # and 3.9 % (the new preset) of M U_max off it at l0 = 5 mm (2.8 % and 4.3 % at 1 ms)
    speed = np.array([Piston(STROKE, DURATION, (1.0, 0.0)).kinematics(t)[1][0] for t in time])
    assert np.abs(momentum - mass * speed)[accelerating].max() <= 0.05 * mass * PEAK_SPEED
    # once the piston slows it cannot pull the fluid back: P stays within 0.1 % of its value at the peak
    peak = momentum[accelerating][-1]
    assert np.abs(momentum[~accelerating] - peak).max() <= 1e-3 * peak


def test_fluid_momentum_change_is_the_impulse_of_the_solids():
    # cmps-hs only: the virtual surface particles of the new preset push the free end too (not a pair force)
    run = pushed("cmps-hs")
    mass, momentum = run["mass"], run["momentum"]
    # the fluid pairs of the cmps-corrected gradient and of the collision model cancel (and nu = 0):
    # what the fluid gains is what the solids' pairs give it, to round-off
    total = run["piston"][-1] + run["other"][-1] + run["collision"][-1]
    assert momentum[-1] == pytest.approx(total, rel=1e-12)
    # the piston gives the column M U_max by the peak speed; the channel walls (parallel to the
    # push) should give nothing and give a first-order discretisation error: measured at the peak at
    # the default step (2.0 ms) J_piston = 1.0065 and J_walls = 0.0224 M U_max at l0 = 5 mm (0.990 and
    # 0.022 at 1 ms; 1.0035 and 0.012 at 2.5 mm and 1 ms)
    peak = np.argmin(np.abs(run["time"] - 0.5 * DURATION))
    assert run["piston"][peak] == pytest.approx(mass * PEAK_SPEED, rel=0.03)
    assert abs(run["other"][peak]) <= 0.03 * mass * PEAK_SPEED
    # the piston only pushes: its impulse never decreases
    assert np.all(np.diff(run["piston"]) >= 0.0)


# --- a resume of a moving-wall run is the same run ---------------------------------------------

MOVING_CASE = textwrap.dedent("""
    name = "sloshing-paddle"
    dx = 0.02
    t_end = 0.1
    output_interval = 0.01
    method = "cmps-hs"
    [tank]
    width = 0.4
    height = 0.3
    [[fluid]]
    type = "rectangle"
    x0 = 0.14
    z0 = 0.0
    x1 = 0.4
    z1 = 0.12
    [[wall]]
    type = "rectangle"
    x0 = 0.04
    z0 = 0.0
    x1 = 0.1
    z1 = 0.2
    motion = { type = "sinusoidal", amplitude = [0.01, 0.0], period = 0.2, ramp = 0.05 }
    [[gauge]]
    name = "paddle"
    position = [0.1, 0.02]
""")


def test_resume_of_a_moving_wall_run_is_bitwise_the_same_run(tmp_path, monkeypatch):
    path = tmp_path / "paddle.toml"
    path.write_text(MOVING_CASE)
    argv = ["run", str(path), "--checkpoint-every", "2"]
    assert main([*argv, "--out", str(tmp_path / "reference")]) == 0
    with monkeypatch.context() as patch:
        patch.setattr(Simulation, "step", failing_step(67))
        assert main([*argv, "--out", str(tmp_path / "stopped")]) == 1
    assert main(["run", "--resume", "--out", str(tmp_path / "stopped"), "--checkpoint-every", "2"]) == 0
    runs = [ra.open_run(tmp_path / name) for name in ("reference", "stopped")]
    (reference, reference_probes), (resumed, resumed_probes) = runs
    for name in [*reference.data_vars, "time"]:
        np.testing.assert_array_equal(resumed[name].values, reference[name].values, err_msg=name)
    for name in [*reference_probes.data_vars, "time"]:
        np.testing.assert_array_equal(resumed_probes[name].values, reference_probes[name].values, err_msg=name)
    # the paddle did move, and its archived positions are r0 + d(t)
    kind, x = reference["kind"].values, reference["x"].values
    paddle = (kind == KIND_WALL) & (x[0] > 0.04) & (x[0] < 0.1) & (reference["z"].values[0] > 0.0)
    assert np.count_nonzero(paddle) == 2 * (3 + 10) - 4
    motion = Sinusoidal((0.01, 0.0), 0.2, 0.0, 0.05)
    displacement = np.array([motion.kinematics(t)[0][0] for t in reference["time"].values])
    assert np.abs(displacement).max() > 0.005
    np.testing.assert_allclose(x[:, paddle], x[0, paddle] + displacement[:, None], atol=1e-7)  # float32 archive
    for ds in (*runs[0], *runs[1]):
        ds.close()


@pytest.mark.parametrize("motion", [Sinusoidal((0.01, 0.002), 0.5, 0.3), Piston(0.12, 0.4, (3.0, 4.0), 0.1),
                                    Table((0.0, 0.1, 0.3, 0.35), ((0.0, 0.0), (0.02, 0.01), (-0.01, 0.0), (0.0, 0.0)))])
def test_peak_speed_is_the_largest_wall_speed(motion):
    # catches: a peak speed off by the 2 pi of the sinusoid or the 2 of the piston's s', the
    # direction's length counted, or the table's derivative order wrong; measured against |d'| at
    # 20,001 times over the motion (a sinusoid's peak within 1e-6 of it, the table's within 1e-4)
    times = np.linspace(0.0, 0.6, 20_001)
    sampled = max(math.hypot(*motion.kinematics(t)[1]) for t in times)
    assert motion.peak_speed == pytest.approx(sampled, rel=1e-4)


@pytest.mark.parametrize("motion", [Sinusoidal((0.01, 0.002), 0.5, 0.3), Sinusoidal((0.01, 0.002), 0.5, 0.3, 0.05),
                                    Piston(0.12, 0.4, (3.0, 4.0), 0.1),
                                    Table((0.0, 0.1, 0.3, 0.35), ((0.0, 0.0), (0.02, 0.01), (-0.01, 0.0), (0.0, 0.0)))],
                         ids=["sinusoidal", "sinusoidal-short-ramp", "piston", "table"])
def test_peak_acceleration_is_the_largest_wall_acceleration(motion):
    # catches: a peak acceleration off by a power of the sinusoid's 2 pi/T or the piston's 2 pi, a
    # short ramp's r'' f and 2 r' f' left out (there they exceed |A| (2 pi/T)^2: 7.1 times here), or the
    # table's spline sampled between its points; measured against |d''| at 20,001 times over the motion
    times = np.linspace(0.0, 0.6, 20_001)
    sampled = max(math.hypot(*motion.kinematics(t)[2]) for t in times)
    assert motion.peak_acceleration == pytest.approx(sampled, rel=1e-3)


def test_a_wall_driven_case_without_gravity_takes_the_wall_peak_speed_as_its_velocity_scale():
    # the piston channel starts at rest without gravity: its velocity scale is the piston's, 2 S/t_d
    case = parse_case(CHANNEL)
    assert Simulation(case, method_options("cmps-hs"), case.dx).velocity_scale == 2.0 * STROKE / DURATION
