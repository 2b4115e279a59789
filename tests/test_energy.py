"""The fluid's energy budget (mpsval.method.energy): kinetic and potential energy on a hand-built
state, the solids' part of the correction against its pair sum, a free fall whose budget closes to
the integrator's known defect, a piston whose work is the kinetic energy it gives, and the three
series in the run archive across a resume and in archives written before them."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from test_moving_walls import CHANNEL, DURATION, PEAK_SPEED
from test_run_archive import SMALL_CASE, failing_step

from mpsval.cases.builtin import builtin_case
from mpsval.cases.schema import parse_case
from mpsval.cli import main
from mpsval.io import run_archive as ra
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import KIND_FLUID
from mpsval.method.energy import EnergyBudget, kinetic_energy, potential_energy, wall_power
from mpsval.method.neighbours import restricted
from mpsval.method.options import method_options
from mpsval.method.step import Simulation

G = 9.81
ENERGIES = ("kinetic_energy", "potential_energy", "wall_work")


def test_kinetic_and_potential_energy_of_a_hand_built_state():
    # three particles of mass 2 kg: |u|^2 = 25, 1 and 0; heights 1, 2 and -0.5 m above where they started
    mass = 2.0
    vel = np.array([[3.0, 4.0], [0.0, -1.0], [0.0, 0.0]])
    start = np.array([[0.0, 0.0], [5.0, 1.0], [1.0, 0.5]])
    pos = start + np.array([[7.0, 1.0], [-3.0, 2.0], [0.25, -0.5]])
    gravity = np.array([0.0, -G])
    assert kinetic_energy(vel, mass) == 0.5 * mass * (25.0 + 1.0)
    assert potential_energy(pos, start, gravity, mass) == pytest.approx(mass * G * (1.0 + 2.0 - 0.5), rel=1e-15)
    # sideways motion does no work against a vertical g, and a 3-D g along -z weighs the third column
    assert potential_energy(start + [10.0, 0.0], start, gravity, mass) == 0.0
    assert potential_energy(np.array([[0.0, 9.0, 2.0]]), np.zeros((1, 3)), np.array([0.0, 0.0, -G]), 1.0) == 2.0 * G
    # power at the mean velocity: a = (1, 0) on u going from (1, 0) to (3, 0): m a . (2, 0) = 2 m
    assert wall_power(np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([[3.0, 0.0]]), mass) == 2.0 * mass


def test_the_budget_adds_the_wall_work_of_the_active_particles_only():
    budget = EnergyBudget.start(np.zeros((2, 2)), np.array([0.0, -G]), 1000.0, 0.1)
    assert budget.mass == pytest.approx(10.0, rel=1e-15)  # rho dx^2, per metre of width
    active = np.array([True, False])
    acceleration, vel = np.array([[0.0, 2.0], [0.0, 50.0]]), np.array([[0.0, 1.0], [0.0, 1.0]])
    for step in (1, 2):
        energies = budget.after_step(np.array([[0.0, 0.5], [0.0, 9.0]]), vel, vel, acceleration, active, 0.01)
        assert energies.wall_work == pytest.approx(step * 0.01 * budget.mass * 2.0, rel=1e-14)
    assert energies.kinetic == pytest.approx(0.5 * budget.mass, rel=1e-15)
    assert energies.potential == pytest.approx(budget.mass * G * 0.5, rel=1e-15)


@pytest.mark.parametrize("preset", ["cmps", "cmps-hs-hl-wc-asym-vp-shift"])
def test_the_solid_acceleration_is_the_sum_over_the_solid_pairs(preset):
    # cmps-corrected (both presets) is linear in the pairs, (D/n0) sum_j (p_i + p_j) w_ij r_ij/r_ij^2, so
    # the solids' part is the sum over the solid j alone; computed here from the twins' pairs. The new
    # preset's virtual particles add a surface term, which the solids' part must not contain.
    case = builtin_case("hydrostatic")
    sim = Simulation(case, method_options(preset), 0.03)
    for _ in range(3):
        sim.step()
    part, nf = sim.particles, sim.n_fluid
    lists, _ = sim.cache.get(part.pos)
    flags = sim.classify(part.pos, lists)
    p = case.rho * G * np.maximum(0.3 - part.pos[:, -1], 0.0)
    support = sim.stages.walls.gradient_support(part.pos, p, flags.role, lists, sim.n_pressure)
    acceleration = sim.solid_acceleration(*support[:3])
    pos, p, nbrs, _ = support
    i, j, rij, r = ref._pairs(pos, nbrs, sim.lattice.re_n)
    solid = (i < nf) & (part.kind[j] != KIND_FLUID)
    pair = ((p[i] + p[j]) * ref.weight(r, sim.lattice.re_n) / r**2)[:, None] * rij
    expected = -sim.dim / sim.lattice.n0_n / case.rho * np.stack(
        [np.bincount(i[solid], weights=pair[solid, a], minlength=nf) for a in range(sim.dim)], axis=1)
    assert np.abs(expected).max() > 1.0  # the walls hold the bottom rows up against g
    np.testing.assert_allclose(acceleration, expected, rtol=0.0, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("gradient", ["standard", "cmps"])
def test_with_p_hat_the_solid_part_is_the_gradient_less_the_one_without_the_solids(gradient):
    # solid_part leaves out the rows more than two neighbour rings from a solid, where the solids
    # change neither p-hat_i nor p-hat_j; the result must be that of the whole lists
    case = builtin_case("hydrostatic")
    sim = Simulation(case, method_options("mps", {"gradient": gradient}), 0.03)
    for _ in range(3):
        sim.step()
    part, nf, form = sim.particles, sim.n_fluid, sim.stages.gradient
    lists, _ = sim.cache.get(part.pos)
    pos, p = part.pos[: sim.n_pressure], np.random.default_rng(7).uniform(0.0, 3000.0, sim.n_pressure)
    fluid = part.kind[: sim.n_pressure] == KIND_FLUID
    whole = form.of(pos, p, lists.pressure) - form.of(pos, p, restricted(lists.pressure, fluid, fluid))
    assert np.abs(whole[:nf]).max() > 0.0
    np.testing.assert_array_equal(form.solid_part(pos, p, lists.pressure, part.kind)[:nf], whole[:nf])


def test_the_solid_pairs_follow_the_list_they_are_given():
    # solid_part keeps the pairs it takes out of a list while that list comes back (a Verlet list
    # serves several steps); the list of a rebuild, here with the fluid moved along the walls, must
    # give its own pairs
    case = builtin_case("hydrostatic")
    sim = Simulation(case, method_options("cmps"), 0.03)
    part, nf, npr, form = sim.particles, sim.n_fluid, sim.n_pressure, sim.stages.gradient
    p = np.random.default_rng(3).uniform(0.0, 3000.0, npr)
    fluid = part.kind[:npr] == KIND_FLUID
    moved = part.pos.copy()
    moved[:nf, 0] += 1.5 * 0.03
    for pos in (part.pos, moved):
        nbrs = sim.cache.fresh().get(pos)[0].pressure
        expected = form.of(pos[:npr], p, restricted(nbrs, fluid, ~fluid))
        assert np.abs(expected[:nf]).max() > 0.0
        np.testing.assert_array_equal(form.solid_part(pos[:npr], p, nbrs, part.kind), expected)


def test_a_free_fall_loses_the_integrators_energy_and_no_other():
    # No solid and a uniform velocity: no pressure, no viscous term, no collision, so every step is
    # u' = u + dt g, r' = r + dt u'. Then KE + PE changes by -1/2 m |g|^2 dt^2 per particle and step
    # (the symplectic Euler's defect; with r' = r + dt u it would be +), which is the tolerance,
    # up to round-off
    block = {"name": "free-fall", "dx": 0.01, "t_end": 0.05, "nu": 0.0, "domain": [-1.0, -1.0, 1.0, 1.0],
             "fluid": [{"type": "rectangle", "x0": 0.0, "z0": 0.0, "x1": 0.08, "z1": 0.08}]}
    case = parse_case(block)
    sim = Simulation(case, method_options("cmps"), case.dx)
    stats = []
    while not sim.finished(case.t_end):
        stats.append(sim.step())
    last, fluid_mass = stats[-1], sim.energy.mass * sim.n_fluid
    assert last.kinetic_energy == pytest.approx(0.5 * fluid_mass * (G * last.time) ** 2, rel=1e-12)
    defect = -0.5 * fluid_mass * G**2 * sum(s.dt**2 for s in stats)
    assert last.kinetic_energy + last.potential_energy == pytest.approx(defect, rel=1e-9)
    assert abs(defect) < 0.05 * last.kinetic_energy  # the check is far finer than KE itself
    assert all(s.wall_work == 0.0 for s in stats)


def test_the_pistons_work_is_the_kinetic_energy_it_gives_the_fluid():
    # The piston channel of test_moving_walls without gravity: all the fluid's energy comes from the
    # solids. KE - W is what the fluid's own pairs and the collision model do to it; measured at most
    # 1.6 % of 1/2 M U_max^2 with cmps-hs at l0 = 10 mm at the default step (the wall-acceleration
    # limit, 2.8 ms), W = 1.055 of it (0.8 % at 1 ms, and 1.1 % at 5 mm and 1 ms). With gradient = standard
    # (mps) the same W is 0.1-0.2 of KE: its pairs are not antisymmetric, and most of the push
    # reaches the fluid through its own pairs, so its solids' part is no work budget.
    case = parse_case(CHANNEL | {"dx": 0.01})
    sim = Simulation(case, method_options("cmps-hs"), case.dx)
    stats = []
    while not sim.finished(DURATION):
        stats.append(sim.step())
    kinetic = np.array([s.kinetic_energy for s in stats])
    work = np.array([s.wall_work for s in stats])
    scale = 0.5 * sim.energy.mass * sim.n_fluid * PEAK_SPEED**2
    assert work[-1] == pytest.approx(scale, rel=0.15)  # the stroke's 1/2 M U^2, to the discretisation
    assert np.abs(kinetic - work).max() <= 0.02 * scale
    assert all(s.potential_energy == 0.0 for s in stats)


def _energy_series(run_dir):
    with ra.open_probes(run_dir) as probes:
        return {name: probes[name].values.copy() for name in ENERGIES}, {name: probes[name].attrs for name in ENERGIES}


def test_the_archive_holds_the_budget_with_units_and_a_resume_continues_it_bitwise(tmp_path, monkeypatch):
    path = tmp_path / "small.toml"
    path.write_text(SMALL_CASE)
    argv = ["run", str(path), "--t-end", "0.06", "--checkpoint-every", "2"]
    assert main([*argv, "--out", str(tmp_path / "reference")]) == 0
    with monkeypatch.context() as patch:
        patch.setattr(Simulation, "step", failing_step(37))
        assert main([*argv, "--out", str(tmp_path / "stopped")]) == 1
    assert main(["run", "--resume", "--out", str(tmp_path / "stopped")]) == 0
    (reference, attributes), (resumed, _) = (_energy_series(tmp_path / name) for name in ("reference", "stopped"))
    for name in ENERGIES:
        assert attributes[name]["units"] == "J m-1", name
        np.testing.assert_array_equal(resumed[name], reference[name], err_msg=name)
    # a still tank settling: the walls do work, and the checkpoint carried it across the stop at step 37
    assert np.abs(reference["wall_work"][36:]).min() > 0.0
    assert reference["potential_energy"][0] != 0.0 and reference["kinetic_energy"][0] > 0.0


def test_an_archive_without_the_budget_opens_and_resumes_without_it(tmp_path, monkeypatch, capsys):
    path = tmp_path / "small.toml"
    path.write_text(SMALL_CASE)
    out = tmp_path / "old"
    with monkeypatch.context() as patch:
        patch.setattr(Simulation, "step", failing_step(25))
        assert main(["run", str(path), "--out", str(out), "--t-end", "0.04"]) == 1
    _drop_energy_statistics(out / ra.PROBES)
    with ra.open_probes(out) as probes:
        assert "dt" in probes and not any(name in probes for name in ENERGIES)
    assert main(["info", str(out)]) == 0
    assert "gauge bottom     max" in capsys.readouterr().out  # no fluid count: no word of dry gauges
    assert main(["run", "--resume", "--out", str(out)]) == 0
    with ra.open_probes(out) as probes:
        assert probes.sizes["time"] == 40 and not any(name in probes for name in ENERGIES)
    with xr.open_dataset(out / ra.PROBES, group=ra.STATISTICS, decode_times=False) as stats:
        assert "time" not in stats.variables
    with ra.open_probes(out) as probes:
        assert ra.FLUID_COUNT not in probes


def _drop_energy_statistics(probes_path) -> None:
    """probes.nc as it was written before the energy budget: its statistics group without it, and
    without the statistics' time coordinate and the gauges' fluid counts, which came later."""
    root = xr.load_dataset(probes_path, decode_times=False).drop_vars(ra.FLUID_COUNT)
    stats = xr.load_dataset(probes_path, group=ra.STATISTICS, decode_times=False).drop_vars([*ENERGIES, "time"])
    for ds in (root, stats):
        for variable in ds.variables.values():
            variable.encoding.pop("unlimited_dims", None)
    root.to_netcdf(probes_path, unlimited_dims=["time"])
    stats.to_netcdf(probes_path, mode="a", group=ra.STATISTICS, unlimited_dims=["time"])
