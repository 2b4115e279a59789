"""Tests that catch wrong dynamics of the semi-implicit step.

Each test says which bug it catches and where its tolerance comes from. tests/mutations.py
applies the bugs to a copy of the repository and lists the tests that fail for each.
"""

import math

import numpy as np
import pytest
from test_neighbours import as_rows, brute_force

from mpsval.cases import Case
from mpsval.cases.builtin import builtin_case
from mpsval.cases.geometry import Rectangle, Tank
from mpsval.method.neighbours import NeighbourCache
from mpsval.method.options import method_options
from mpsval.method.step import Simulation
from mpsval.vv import reference_data

EPS = np.finfo(np.float64).eps


def collapsing_column(width=0.146, per_width=10, **overrides) -> Case:
    """The column of Koshizuka & Oka (1996) and Martin & Moyce's n^2 = 2: width a = L against the
    left wall, height 2 L, in a tank 4 L long (the front meets the far wall at x/L = 4)."""
    values = {"name": "collapsing-column", "description": "2 L x L water column released at t = 0",
              "fluid": (Rectangle(0.0, 0.0, width, 2.0 * width),), "dx": width / per_width, "t_end": 1.0,
              "tank": Tank(4.0 * width, 3.0 * width), "domain": (-width, -width, 5.0 * width, 4.0 * width)}
    return Case(**{**values, **overrides})


# --- kinematics of the step (Eq. 21) ------------------------------------------------------------

def test_positions_advance_with_the_corrected_velocity():
    # catches: a missing position correction (r = r* without + dt (u - u*)), and the prediction
    # moving particles with u instead of u* (r* = r + dt u). Either breaks r_new = r + dt u_new.
    # Collisions keep it too (they move pos by dt du with vel by du). Tolerance: rounding only:
    # r_new is r plus two rounded increments (each within eps |r| / 2) and dt u_new rounds
    # within a few eps dt |u|, so 4 eps max|r| bounds the difference.
    case = collapsing_column()
    sim = Simulation(case, method_options("cmps-hs"), case.dx)
    nf = sim.n_fluid
    worst = 0.0
    for _ in range(30):
        before = sim.particles.pos[:nf].copy()
        stats = sim.step()
        moved = sim.particles.pos[:nf] - before
        worst = max(worst, float(np.abs(moved - stats.dt * sim.particles.vel[:nf]).max()))
        bound = 4.0 * EPS * float(np.abs(sim.particles.pos[:nf]).max())
        assert worst <= bound, (sim.step_index, worst, bound)
    assert np.abs(sim.particles.vel[:nf]).max() > 0.1  # the column is really falling


# --- pressure: hydrostatics and the projection ---------------------------------------------------

def test_hydrostatic_profile_of_all_fluid_particles():
    # catches: a wrong pressure gradient (sign or scale), a PPE that does not hold the column up,
    # and bias near the bottom wall that one gauge would hide. Every fluid particle's pressure,
    # averaged over the last 0.1 s of 0.5 s (the initial transient has decayed by then), is compared
    # with rho g (H - z) at its mean height. Tolerance: rho g l0. The Dirichlet condition p = 0 is
    # imposed at the centres of the surface particles, which lie within one spacing below the
    # surface, so the head at any depth is known to one spacing. Checked: the RMS error over the
    # particles and the mean of every layer one spacing high (the whole profile p(z)).
    # Measured with mps (1 thread): RMS 0.028 rho g H, worst layer 0.037 rho g H, against l0 / H = 0.05.
    # (cmps-hs, the case's own method, gives RMS 0.050-0.061 rho g H at this spacing, with
    # per-particle errors up to 0.33 rho g H near the walls.)
    case = builtin_case("hydrostatic")  # H = 0.2 m, dx = H / 20
    depth, rho_g, dx = 0.2, case.rho * 9.81, case.dx
    sim = Simulation(case, method_options("mps"), dx)
    nf = sim.n_fluid
    pressure, height, samples = np.zeros(nf), np.zeros(nf), 0
    while not sim.finished(0.5):
        sim.step()
        if sim.time > 0.4:
            pressure += sim.particles.p[:nf]
            height += sim.particles.pos[:nf, 1]
            samples += 1
    pressure, height = pressure / samples, height / samples
    error = (pressure - rho_g * (depth - height)) / (rho_g * depth)
    tolerance = dx / depth
    rms = math.sqrt(float(np.mean(error**2)))
    layer = np.floor(height / dx).astype(int)
    layer_means = {int(k): float(error[layer == k].mean()) for k in np.unique(layer)}
    print(f"hydrostatic profile: RMS {rms:.4f}, worst layer {max(map(abs, layer_means.values())):.4f} rho g H")
    assert len(layer_means) >= 19  # the profile covers the whole depth
    assert rms <= tolerance, rms
    for k, mean in layer_means.items():
        assert abs(mean) <= tolerance, (k, mean)


def test_projection_resists_a_compression_in_the_step_that_predicts_it():
    # catches: a PPE source evaluated with the number density n at the start of the step
    # instead of n* at the predicted positions (Eq. 10 needs n*), and a pressure gradient of the
    # wrong sign. A free square block (no gravity) starts on the lattice (n = n0) in uniform
    # compression u = -eps (r - c): only n* carries the compression, so with n the first pressure
    # is zero. With n* the correction removes a fraction gamma G of the predicted compression,
    # gamma = density_relaxation = 0.2 and G the operators' gain, between 1 and the lattice-sum
    # ratio 1.4 (MethodOptions docstring). Asserted: the interior velocity divergence drops by
    # between gamma / 2 and 2 gamma (a factor of two around gamma either way, loose on purpose).
    # Measured: 0.270 (G = 1.35); with n instead of n* it is 0.
    side, dx, eps = 0.2, 0.01, 1.0
    case = Case(name="compressed-block", description="free block in uniform compression", gravity=(0.0, 0.0),
                fluid=(Rectangle(0.0, 0.0, side, side),), dx=dx, t_end=1.0, nu=0.0,
                velocity_gradient=((-eps, 0.0), (0.0, -eps)), velocity_offset=(eps * side / 2, eps * side / 2),
                domain=(-side, -side, 2 * side, 2 * side))
    options = method_options("cmps", {"collision": False})
    sim = Simulation(case, options, dx)
    nf = sim.n_fluid
    pos = sim.particles.pos[:nf]
    interior = (np.abs(pos - side / 2) < side / 2 - options.re_lap_over_l0 * dx).all(axis=1)

    def divergence():
        # least-squares velocity gradient over the interior particles
        centred = pos[interior] - pos[interior].mean(axis=0)
        vel = sim.particles.vel[:nf][interior]
        gradient, *_ = np.linalg.lstsq(centred, vel - vel.mean(axis=0), rcond=None)
        return float(np.trace(gradient))

    before = divergence()
    sim.step()
    pos = sim.particles.pos[:nf]
    reduction = 1.0 - divergence() / before
    gamma = options.density_relaxation
    print(f"compression removed in one step: {reduction:.3f} (gamma = {gamma})")
    assert gamma / 2 <= reduction <= 2 * gamma, reduction


# --- viscosity ------------------------------------------------------------------------------------

def test_viscous_prediction_is_nu_times_the_laplacian_of_a_quadratic_shear():
    # catches: a dropped (or mis-scaled) viscous term. Water's nu = 1e-6 m^2/s changes a dam break
    # by nothing measurable, so a free block with no gravity and nu = 1e-2 m^2/s gets the shear
    # u = U (z - c)^2 / h^2, for which nu lap u = 2 nu U / h^2 everywhere. On the lattice Eq. 6 is
    # exact for a quadratic (sum r^2 w = lambda n0, so the linear terms cancel and the quadratic
    # ones give 2 a), so interior particles (full support, more than re_lap from the surface) gain
    # dt nu lap u in one step. The pressure correction adds only a term second order in the shear
    # displacement per step (dt u / l0 = 1e-3, so about 1e-6 of the viscous gain by the Eq. 10
    # estimate). Tolerance 1e-3 relative, far above that estimate and far below a missing term (1).
    # Measured: 2.7e-15 (rounding: the pressure correction of this step is negligible).
    side, dx, nu, speed = 0.2, 0.01, 1.0e-2, 0.01
    case = Case(name="sheared-block", description="free block in quadratic shear", gravity=(0.0, 0.0),
                fluid=(Rectangle(0.0, 0.0, side, side),), dx=dx, t_end=1.0, nu=nu,
                domain=(-side, -side, 2 * side, 2 * side))
    options = method_options("cmps", {"collision": False})
    sim = Simulation(case, options, dx)
    nf, part = sim.n_fluid, sim.particles
    half = side / 2
    part.vel[:nf, 0] = speed * ((part.pos[:nf, 1] - half) / half) ** 2
    interior = (np.abs(part.pos[:nf] - half) < half - options.re_lap_over_l0 * dx).all(axis=1)
    before = part.vel[:nf].copy()
    stats = sim.step()
    expected = stats.dt * nu * 2.0 * speed / half**2
    gain = part.vel[:nf][interior] - before[interior]
    deviation = float(np.abs(gain[:, 0] / expected - 1.0).max())
    print(f"viscous gain: dt nu lap u = {expected:.3e} m/s, worst relative deviation {deviation:.2e}")
    assert interior.sum() >= 16
    assert deviation <= 1e-3, deviation
    assert np.abs(gain[:, 1]).max() <= 1e-3 * expected


# --- neighbour lists ------------------------------------------------------------------------------

def test_neighbour_cache_rebuilds_exactly_when_a_particle_moved_half_the_skin():
    # catches: a Verlet list that is never (or too late, or needlessly) rebuilt, and lists that
    # differ from a brute-force search. Exact rule (no tolerance): rebuilt iff some particle moved
    # more than skin / 2 from where the list was built; a fresh list equals brute force at each
    # radius + skin; a reused list still holds every pair within the radius at the new positions.
    from conftest import perturbed_lattice

    pos = perturbed_lattice(2, 12, 0.2, seed=7)
    wide, near, skin, n_pressure, n_fluid = 4.0, 2.1, 0.5, 100, 80
    cache = NeighbourCache(wide, near, skin, n_pressure, n_fluid)
    rng = np.random.default_rng(11)
    anchor, decisions = None, []
    for step in range(40):
        if step:
            moved = np.zeros_like(pos)
            k = rng.integers(len(pos))
            # one particle moves by a random fraction of the skin; the rest jiggle far below it
            moved[k] = rng.uniform(-0.45, 0.45, 2) * skin
            moved += rng.uniform(-1e-3, 1e-3, pos.shape) * skin
            pos = pos + moved
        lists, rebuilt = cache.get(pos)
        expected = anchor is None or float(np.sqrt(((pos - anchor) ** 2).sum(axis=1)).max()) > 0.5 * skin
        assert rebuilt == expected, step
        decisions.append(rebuilt)
        if rebuilt:
            anchor = pos.copy()
            for got, radius, count in ((lists.wide, wide + skin, len(pos)), (lists.near, near + skin, len(pos)),
                                       (lists.pressure, near + skin, n_pressure)):
                truth = brute_force(pos[:count], radius)
                rows = as_rows(got)
                assert len(rows) == count
                for i in range(count):
                    np.testing.assert_array_equal(rows[i], truth[i])
            # the fluid's rows of the wide list, the others empty
            truth, rows = brute_force(pos, wide + skin), as_rows(lists.fluid_wide)
            assert len(rows) == len(pos)
            for i in range(len(pos)):
                np.testing.assert_array_equal(rows[i], truth[i] if i < n_fluid else [])
        for got, radius, count in ((lists.wide, wide, len(pos)), (lists.near, near, len(pos)),
                                   (lists.pressure, near, n_pressure)):
            truth = brute_force(pos[:count], radius)
            rows = as_rows(got)
            for i in range(count):
                assert set(truth[i]) <= set(rows[i]), (step, i)
    assert 3 <= sum(decisions) <= 37  # both branches were exercised
    # at the threshold: a fresh list, then one particle 0.49 and 0.51 skin away from its anchor
    _, rebuilt = cache.get(pos + np.array([0.0, 1.0]))  # every particle moved by 2 skin
    assert rebuilt
    anchor = pos + np.array([0.0, 1.0])
    for fraction, expected in ((0.49, False), (0.51, True)):
        shifted = anchor.copy()
        shifted[5, 0] += fraction * skin
        assert cache.get(shifted)[1] == expected, fraction


def test_trajectories_do_not_depend_on_the_neighbour_skin():
    # catches: a stale Verlet list (not rebuilt when it should be) and operators that do not cut
    # pairs at their own radius. Operators cut at re and rows are ascending, so every skin gives
    # the same sums in the same order: bitwise equality (no tolerance) over 60 steps of a falling
    # column, in which the lists of the three skins are rebuilt at different steps.
    case = collapsing_column()
    runs = {}
    for skin in (0.0, 0.5, 1.5):
        sim = Simulation(case, method_options("cmps-hs", {"neighbour_skin_over_l0": skin}), case.dx)
        rebuilds = sum(sim.step().neighbour_rebuilt for _ in range(60))
        runs[skin] = (sim.particles.pos.copy(), sim.particles.vel.copy(), sim.particles.p.copy(), rebuilds)
    assert len({run[3] for run in runs.values()}) == 3, {skin: run[3] for skin, run in runs.items()}
    for skin in (0.5, 1.5):
        for k, name in enumerate(("pos", "vel", "p")):
            np.testing.assert_array_equal(runs[skin][k], runs[0.0][k], err_msg=f"{name}, skin {skin} l0")


# --- validation: the surge front -------------------------------------------------------------------

@pytest.mark.validation
def test_surge_front_of_a_collapsing_column_against_martin_moyce_and_koshizuka_oka():
    # catches: dynamics that release the column too slowly or too fast (gravity, pressure,
    # boundary or time-integration errors). Column 2 L high and L wide (n^2 = 2), L = 0.146 m as in
    # Koshizuka & Oka (1996), at L / 10. Compared up to x/L = 3 in Martin & Moyce's variables
    # T = t sqrt(2 g / L), Z = x_front / L, with x_front the leading particle's centre + l0 / 2.
    # Band: at each experimental T, from the lowest experiment (Martin & Moyce a = 1.125 in and
    # 2.25 in, Koshizuka & Oka in two digitisations) to the highest of the experiments and of the
    # MPS computation published with them (Koshizuka & Oka 1996), widened by one spacing l0 / L:
    # a particle front is resolved to one spacing.
    # Finding (measured): the simulated front runs AHEAD of every experiment, by up to 0.18 L at
    # L / 10 and 0.22 L at L / 20 (it does not converge towards them), as Koshizuka & Oka's own MPS
    # result does; it stays below that MPS result. The test therefore cannot hold the front to the
    # experimental scatter alone; it prints the excess over it. Measured at L / 10: Z minus the
    # highest experiment -0.045 ... +0.176, minus the lowest down to -0.040 (before T = 0.42, while
    # the front has moved less than one spacing), against the margin 0.1.
    directory = reference_data.data_dir()
    if directory is None:
        pytest.skip("no reference data: set MPSVAL_DATA or provide ../shared/data (Martin & Moyce, Koshizuka & Oka)")
    series = reference_data.surge_front(directory)
    experiments = [s for s in series if s.experiment]
    case = collapsing_column()
    width, dx = 0.146, case.dx
    sim = Simulation(case, method_options(case.method), dx)
    nf, scale = sim.n_fluid, math.sqrt(2.0 * 9.81 / width)
    T, Z = [0.0], [1.0]
    while Z[-1] < 3.0 and T[-1] < 4.0:
        sim.step()
        T.append(sim.time * scale)
        Z.append((sim.particles.pos[:nf, 0].max() + dx / 2) / width)
    assert Z[-1] >= 3.0, "the front did not reach x/L = 3 by T = 4"
    times = np.unique(np.concatenate([s.T[s.Z <= 3.0] for s in experiments]))
    times = times[(times > 0.0) & (times <= T[-1])]
    simulated = np.interp(times, T, Z)
    low, high_experiment, count = reference_data.envelope(experiments, times)
    _, high, _ = reference_data.envelope(series, times)
    margin = dx / width
    excess = simulated - high_experiment
    print(f"surge front at {len(times)} experimental times: Z - highest experiment from {excess.min():+.3f} "
          f"to {excess.max():+.3f}; Z - lowest experiment down to {(simulated - low).min():+.3f}; margin {margin:.3f}")
    assert (count >= 1).all() and len(times) >= 15
    assert (simulated >= low - margin).all(), list(zip(times, simulated, low, strict=True))
    assert (simulated <= high + margin).all(), list(zip(times, simulated, high, strict=True))


# --- restarts and checkpoints ---------------------------------------------------------------------

def test_checkpoint_interval_does_not_change_the_run(tmp_path):
    # catches: taking a checkpoint that changes the state (e.g. Simulation.state() resetting the AMG
    # hierarchy, or the neighbour list), which makes a trajectory depend on how often it is saved.
    # No tolerance: the archives of a run checkpointed every 3 snapshots and one every 7 must be
    # bitwise equal (every variable of particles.nc and probes.nc). A falling column moves, so the
    # PPE matrix and the neighbour lists change between checkpoints.
    import netCDF4

    from mpsval.io import run_archive as ra
    from mpsval.runner import prepare, run

    case = collapsing_column(per_width=8, t_end=0.08, output_interval=0.004)
    archives = {}
    for every in (3, 7):
        out = tmp_path / f"every{every}"
        outcome = run(prepare(case, out), out, checkpoint_every=every)
        assert outcome.snapshots == 21
        archives[every] = out
        assert len(list((out / ra.CHECKPOINTS).glob("*.npz"))) >= 1
    for name in (ra.PARTICLES, ra.PROBES):
        with netCDF4.Dataset(archives[3] / name) as a, netCDF4.Dataset(archives[7] / name) as b:
            assert set(a.variables) == set(b.variables)
            for variable in a.variables:
                np.testing.assert_array_equal(a[variable][...], b[variable][...], err_msg=f"{name}:{variable}")
