"""Cost of mpsval against two peer codes, PySPH (IISPH) and SPlisHSPlasH (DFSPH), on a 2-D dam break.

What is compared, for every code at equal OpenMP thread count (1 and 2 by default,
``OMP_WAIT_POLICY=PASSIVE``), all from a wall clock around the time loop alone:

* microseconds per particle-step, ``loop seconds / (steps * particles)``, where ``particles``
  counts every particle the code carries, fluid and wall (mpsval's wall and dummy particles,
  PySPH's boundary array, SPlisHSPlasH's boundary particles). The table also gives the same time
  divided by the fluid particles alone ("us/fluid-p"), the figure in which DFSPH's cost was stated
  before this benchmark existed (1.4-1.5 us per fluid-particle-step on 1 thread on this machine
  kind; this benchmark measures it again, column us_per_fluid_particle_step of peer.csv);
* seconds of wall time per simulated second, ``loop seconds / simulated time``, where the
  simulated time is the physical time that the timed steps advanced, beside the steps per
  simulated second: the codes choose their time steps differently, so this compares the cost of
  the same stretch of flow rather than of the same number of steps.

Ratios mpsval / peer of both figures are printed for each mpsval preset against each peer at each
thread count: below 1 means mpsval is cheaper. ``reports/bench/peer.csv`` has one row per run; an
mpsval row also holds its ratios against each peer at its thread count.

mpsval: the 2-D Lobovsky dam break (``mpsval/cases/dam-break-lobovsky``) at dx = 5 mm (9,480
particles, 7,200 of them fluid) with the presets cmps-hs and cmps-hs-hl-wc-asym-vp-shift, run in
this process through ``benchmarks/solver.py``'s ``run()``, which times the ``sim.step()`` loop from the first step.

The peers run in the separate virtual environment ``.venv-peer`` (``make bench-peer`` builds it
from ``benchmarks/peer-requirements.txt``), each in a subprocess with ``OMP_NUM_THREADS`` set:
this file re-run with the peer interpreter and a driver sub-command (``_drive_pysph``,
``_drive_splishsplash``).

PySPH: its own example ``pysph.examples.dam_break_2d`` with ``--scheme iisph --openmp``, run
through a thin subclass for two reasons:

* the example's ``--dx`` moves the particles but leaves their smoothing length and mass at the
  module defaults for dx = 0.03 (h = 0.039, m = 0.9); at a finer dx that makes every particle
  see about three times too many neighbours and the run blows up within a few steps. The
  subclass sets h = hdx * dx and m = rho0 * dx**2 after the example has built its particles;
  nothing else of the example (geometry, scheme, kernel, time step rule, nu = 0) is changed;
* it reads PySPH's own step counter (``solver.count``) and end time once the run is done,
  since with ``--disable-output`` PySPH writes no file that records them.

The PySPH spacing (default 0.0175 m) is chosen so that its particle count (fluid + 4 wall
layers of its 4 m x 4 m tank) is within 15 % of mpsval's. Where the PySPH figures come from, all
PySPH's own: particle counts from the "No of particles" block of its log file; the loop time from
its info file's ``cpu_time`` (despite the name a ``time.time()`` wall-clock difference around
``solver.solve()``, the same figure the log prints as "Run took"); the step count from
``solver.count``; it starts at t = 0, so its end time is the simulated time. Compiling the
generated code happens in PySPH's setup, outside that interval, and a one-step warm-up run first
does the compilation so the measured runs start from a filled cache. The loop time also holds one
extra acceleration evaluation that PySPH makes before its first step, an overestimate of about
1/steps (0.1 % at 1000 steps), which is left in rather than cancelled by subtracting a shorter
run, because the difference of two runs would time a later stretch of the flow than mpsval's
steps 1..N.

SPlisHSPlasH: the wheel ``pysplishsplash`` (2.19.0, pinned), on a scene that this file writes to
the work directory at run time from mpsval's case (``splishsplash_scene``):

* 2-D (``sim2D``); mpsval's tank, 1.61 m wide with 0.6 m walls and an open top, as a mesh of its
  bottom and side walls (SPlisHSPlasH samples a 2-D wall where the mesh cuts z = 0); the water
  column a fluid block on mpsval's rectangle, 0.6 m x 0.3 m, which SPlisHSPlasH fills on a
  square lattice of spacing 2r from one spacing inside the block's faces (its own block rule);
  mpsval's density and gravity;
* DFSPH (``simulationMethod`` 4, the numbering of the wheel's ``SimulationMethods`` enum, which
  the driver checks) with its default solver settings and default CFL rule (``cflMethod`` 1,
  ``cflFactor`` 0.5), but for the cap on the step, ``cflMaxTimeStepSize``: its default, 0.005 s,
  is the cap of the wheel's own 2-D dam break scene, whose r is 0.025 m. Here it lets the second
  step, from rest, run 5 ms: at r = 2.5 mm that threw particles through the wall, at 2.25 mm the
  steps then shrank to near their 0.1 ms floor (200 steps covered 0.03 s of flow in 9 times the
  loop time). The cap is therefore scaled with the radius, as the CFL step is, to
  0.005 s * r / 0.025 m (0.45 ms), and the CFL rule sets every step after the first few
  (0.3-0.4 ms);
* walls of boundary particles (Akinci et al. 2012, ``boundaryHandlingMethod`` 0) instead of the
  default volume maps, so that SPlisHSPlasH carries its wall as particles, one layer at most
  1.75 r apart, as the other codes carry theirs, and the counts compare like with like;
* SPlisHSPlasH's default material, with no viscosity, vorticity or surface tension model (as
  PySPH's example, nu = 0; mpsval carries water's 1e-6 m^2/s);
* particle radius r = 2.25 mm (default of ``--splishsplash-radius``), chosen so that fluid +
  boundary particles are within 15 % of mpsval's count: 8,712 fluid and 719 boundary particles,
  9,431 in all, against mpsval's 9,480. At mpsval's own spacing (r = 2.5 mm) SPlisHSPlasH would
  carry 7,021 + 645 = 7,666 (-19 %): its single wall layer against mpsval's 2,280 wall and dummy
  particles. "particles" (and the ratios) count fluid + boundary particles; "fluid" the fluid
  particles alone. The fluid share differs (mpsval 76 %, PySPH 70 %, SPlisHSPlasH 92 %) and a
  wall particle costs less than a fluid one in each code, which "us/fluid-p" shows the other way;
* the block's lattice starts 0.09 % above the rest density (SPlisHSPlasH gives a particle the
  volume (2r)^2), which DFSPH removes in its first steps: the column starts with a spurious
  stir of about 0.3 m/s, SPlisHSPlasH's own start-up;
* no output: no GUI (``SimulatorBase.init(useGui=False)``) and no partio, VTK, rigid-body or
  state export.

The SPlisHSPlasH driver times what its Python API lets it separate: ``runSimulation()`` is the
only call that does SPlisHSPlasH's deferred set-up (boundary volumes, first neighbourhood search),
so it runs with ``stopAt`` just above 0, which makes it return after its first step (1 ms,
SPlisHSPlasH's initial step); the clock (``time.perf_counter``) then runs around N calls of
``timeStepNoGUI()``, one time step each, so the timed steps are steps 2..N+1 and the set-up is
outside. The simulated time is read from SPlisHSPlasH's ``TimeManager`` before and after the
loop; the ``TimeManager`` keeps no step count, so the steps are the calls. The wheel bundles its
own libgomp, which honours ``OMP_NUM_THREADS`` (checked: at 2 the loop runs on two OpenMP threads
that share its CPU time about evenly, per-thread times from /proc).

The run stops if the peer venv is missing or if a peer's particle count differs from mpsval's by
more than 15 %. The codes step differently (IISPH and DFSPH with adaptive CFL steps, mpsval with
its own step rule), so the same number of steps covers different stretches of physical time:
the table gives each. The machine may be shared: ratios within one run are what count.
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASE = "dam-break-lobovsky"
PYSPH = "PySPH IISPH"
SPLISHSPLASH = "SPlisHSPlasH DFSPH"
PEERS = (PYSPH, SPLISHSPLASH)
PYSPH_DRIVER = "pysph-driver"
SPLISHSPLASH_DRIVER = "splishsplash-driver"
PYSPH_NAME = "dam_break_2d"
DRIVER_RESULT = "driver_result.json"
MAX_COUNT_MISMATCH = 0.15

#: SPlisHSPlasH's numbering (its SimulationMethods and BoundaryHandlingMethods enums)
DFSPH = 4
AKINCI_BOUNDARY_PARTICLES = 0
#: the wheel's own 2-D dam break scene: cflMaxTimeStepSize 0.005 s at particleRadius 0.025 m
DT_CAP_PER_RADIUS = 0.005 / 0.025
#: half the depth (m) of the slab that the tank mesh and fluid block span across z = 0; any
#: depth over three particle diameters will do, SPlisHSPlasH leaves a shallower block empty
SLAB_HALF_DEPTH = 0.5
#: a stop time short of SPlisHSPlasH's first step (1 ms): runSimulation() returns after it
STOP_AFTER_FIRST_STEP = 1e-9
SPLISHSPLASH_EXPORTS = ("enablePartioExport", "enableVTKExport", "enableRigidBodyExport", "enableRigidBodyVTKExport",
                        "enableStateExport")


@dataclass
class Measurement:
    code: str
    threads: int
    #: every particle the code carries: fluid and wall (wall and dummy, or boundary, particles)
    particles: int
    fluid_particles: int
    steps: int
    loop_seconds: float
    #: the physical time that the timed steps advanced
    simulated_seconds: float
    #: the physical time at the end of the run
    t_end: float

    @property
    def us_per_particle_step(self) -> float:
        return self.loop_seconds * 1e6 / (self.steps * self.particles)

    @property
    def us_per_fluid_particle_step(self) -> float:
        return self.loop_seconds * 1e6 / (self.steps * self.fluid_particles)

    @property
    def wall_seconds_per_simulated_second(self) -> float:
        return self.loop_seconds / self.simulated_seconds

    @property
    def steps_per_simulated_second(self) -> float:
        return self.steps / self.simulated_seconds


DERIVED = ("us_per_particle_step", "us_per_fluid_particle_step", "wall_seconds_per_simulated_second",
           "steps_per_simulated_second")


@dataclass(frozen=True)
class Ratio:
    """mpsval's cost over a peer's, two runs at the same thread count."""

    mpsval: Measurement
    peer: Measurement

    @property
    def per_particle_step(self) -> float:
        return self.mpsval.us_per_particle_step / self.peer.us_per_particle_step

    @property
    def per_simulated_second(self) -> float:
        return self.mpsval.wall_seconds_per_simulated_second / self.peer.wall_seconds_per_simulated_second


def _run_driver(peer_python: Path, driver_args: list[str], threads: int, out_dir: Path,
                extra_env: dict[str, str] | None = None) -> None:
    """This file, re-run with the peer interpreter as a driver, OMP_NUM_THREADS set, in out_dir."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), **(extra_env or {}))
    command = [str(peer_python), str(Path(__file__).resolve()), *driver_args]
    completed = subprocess.run(command, check=False, env=env, cwd=out_dir, capture_output=True, text=True)
    if completed.returncode != 0:
        sys.stderr.write(completed.stdout + completed.stderr)
        raise RuntimeError(f"peer run failed (exit {completed.returncode}): {' '.join(command)}")


def _drive_pysph(pysph_args: list[str]) -> None:
    """Run PySPH's dam_break_2d example (in the peer venv) with h and m made consistent with --dx."""
    from pysph.examples.dam_break_2d import DamBreak2D
    from pysph.examples.dam_break_2d import ro as rest_density

    class ConsistentDamBreak2D(DamBreak2D):
        def create_particles(self):  # type: ignore[no-untyped-def]
            arrays = super().create_particles()
            for array in arrays:
                array.h[:] = self.h
                array.m[:] = rest_density * self.dx**2
            return arrays

    app = ConsistentDamBreak2D(fname=PYSPH_NAME)
    app.run(pysph_args)
    result = {"steps": int(app.solver.count), "t_end": float(app.solver.t)}
    Path(app.output_dir, DRIVER_RESULT).write_text(json.dumps(result))


def _particles_from_log(log_text: str) -> dict[str, int]:
    block = log_text.split("No of particles:", 1)
    if len(block) < 2:
        raise RuntimeError("PySPH log has no 'No of particles' block")
    counts: dict[str, int] = {}
    for line in block[1].splitlines()[1:]:
        match = re.fullmatch(r"\s+(\w+): (\d+)\s*", line)
        if match is None:
            break
        counts[match.group(1)] = int(match.group(2))
    counts.pop("Total", None)
    if not counts:
        raise RuntimeError("PySPH log lists no particle arrays")
    return counts


def run_pysph(peer_python: Path, threads: int, steps: int, dx: float, out_dir: Path) -> Measurement:
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in (f"{PYSPH_NAME}.info", f"{PYSPH_NAME}.log", DRIVER_RESULT):
        (out_dir / stale).unlink(missing_ok=True)
    # PySPH and compyle keep generated code and their config under $HOME: a home of its own under
    # build/ keeps a user's ~/.compyle/config.py (compiler flags) out of the measurement
    home = out_dir.parent / "home"
    home.mkdir(parents=True, exist_ok=True)
    _run_driver(peer_python, [PYSPH_DRIVER, "--scheme", "iisph", "--dx", repr(dx), "--openmp", "--max-steps", str(steps),
                              "--disable-output", "--quiet", "--directory", str(out_dir)],
                threads, out_dir, {"HOME": str(home)})
    info = json.loads((out_dir / f"{PYSPH_NAME}.info").read_text())
    if not info.get("completed"):
        raise RuntimeError(f"PySPH reports the run in {out_dir} as not completed")
    driver = json.loads((out_dir / DRIVER_RESULT).read_text())
    counts = _particles_from_log((out_dir / f"{PYSPH_NAME}.log").read_text())
    t_end = float(driver["t_end"])
    return Measurement(PYSPH, threads, sum(counts.values()), counts["fluid"], int(driver["steps"]),
                       float(info["cpu_time"]), t_end, t_end)


def write_tank_mesh(path: Path, width: float, height: float) -> None:
    """mpsval's open tank as an OBJ mesh: its left, bottom and right walls extruded across the slab.

    In 2-D SPlisHSPlasH samples a wall where the mesh cuts the plane z = 0, so the tank needs no
    front or back face and, open like mpsval's, no lid.
    """
    profile = [(0.0, height), (0.0, 0.0), (width, 0.0), (width, height)]
    vertices = [(x, y, z) for z in (-SLAB_HALF_DEPTH, SLAB_HALF_DEPTH) for x, y in profile]
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices]
    # OBJ numbers vertices from 1; the wall from profile point k to k + 1 is the quad between the
    # back (1..n) and front (n + 1..2n) copies of that edge, as two triangles
    n = len(profile)
    for k in range(1, n):
        back, back_next, front, front_next = k, k + 1, n + k, n + k + 1
        lines += [f"f {back} {back_next} {front_next}", f"f {back} {front_next} {front}"]
    path.write_text("\n".join(lines) + "\n")


def splishsplash_scene(radius: float, tank_mesh: Path) -> dict:
    """SPlisHSPlasH's scene of mpsval's dam break (each choice: the module docstring)."""
    from mpsval.cases.builtin import builtin_case

    case = builtin_case(CASE)
    (column,) = case.fluid
    gravity_x, gravity_z = case.gravity
    write_tank_mesh(tank_mesh, case.tank.width, case.tank.height)
    return {
        "Configuration": {
            "sim2D": True,
            "particleRadius": radius,
            "simulationMethod": DFSPH,
            "boundaryHandlingMethod": AKINCI_BOUNDARY_PARTICLES,
            "cflMaxTimeStepSize": DT_CAP_PER_RADIUS * radius,
            "gravitation": [gravity_x, gravity_z, 0.0],
            **dict.fromkeys(SPLISHSPLASH_EXPORTS, False),
        },
        "Materials": [{"id": "Fluid", "density0": case.rho}],
        "RigidBodies": [{"geometryFile": str(tank_mesh), "isWall": True}],
        "FluidBlocks": [{"id": "Fluid", "start": [column.x0, column.z0, -SLAB_HALF_DEPTH],
                         "end": [column.x1, column.z1, SLAB_HALF_DEPTH]}],
    }


def _drive_splishsplash(driver_args: list[str]) -> None:
    """Run SPlisHSPlasH (in the peer venv) on a scene: set-up and first step, then the timed steps."""
    # SPlisHSPlasH reads a relative scene path against its own executable's folder
    scene, steps = Path(driver_args[0]).resolve(), int(driver_args[1])
    # the wheel bundles its own libglvnd (libGLdispatch, libGLX, libOpenGL) but links the system's
    # libGL through its bundled libGLU; the system's libGLX then initialises against the bundled
    # libGLdispatch and the import dies (SIGSEGV in __glDispatchInit, seen on Debian 12). The
    # system's libGL loaded first and global makes both resolve to the system's libglvnd.
    ctypes.CDLL("libGL.so.1", mode=ctypes.RTLD_GLOBAL)
    import pysplishsplash as sph

    base = sph.Exec.SimulatorBase()
    base.init(sceneFile=str(scene), outputDir=str(scene.parent), useGui=False, initialPause=False, useCache=False)
    base.initSimulation()
    simulation = sph.Simulation.getCurrent()
    # a scene key SPlisHSPlasH does not know is ignored without a word: check the ones that matter
    read_back = (simulation.is2DSimulation(), simulation.getSimulationMethod(), int(simulation.getBoundaryHandlingMethod()))
    if read_back != (True, DFSPH, AKINCI_BOUNDARY_PARTICLES):
        raise RuntimeError(f"SPlisHSPlasH read {scene} as (2-D, method, boundary handling) = {read_back}")
    base.setValueFloat(base.STOP_AT, STOP_AFTER_FIRST_STEP)
    base.runSimulation()
    # a negative stop time is none: from here every timeStepNoGUI() makes one time step
    base.setValueFloat(base.STOP_AT, -1.0)
    clock = sph.TimeManager.getCurrent()
    simulated_from = clock.getTime()
    start = time.perf_counter()
    for _ in range(steps):
        if not base.timeStepNoGUI():
            raise RuntimeError("SPlisHSPlasH stopped before the last timed step")
    loop_seconds = time.perf_counter() - start
    result = {
        "fluid": sum(simulation.getFluidModel(i).numActiveParticles() for i in range(simulation.numberOfFluidModels())),
        "boundary": sum(simulation.getBoundaryModel(i).numberOfParticles()
                        for i in range(simulation.numberOfBoundaryModels())),
        "steps": steps, "loop_seconds": loop_seconds, "t_start": simulated_from, "t_end": clock.getTime(),
    }
    (scene.parent / DRIVER_RESULT).write_text(json.dumps(result))


def run_splishsplash(peer_python: Path, threads: int, steps: int, radius: float, out_dir: Path) -> Measurement:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / DRIVER_RESULT).unlink(missing_ok=True)
    scene = out_dir / "dam_break_2d.json"
    scene.write_text(json.dumps(splishsplash_scene(radius, out_dir / "tank.obj"), indent=2))
    _run_driver(peer_python, [SPLISHSPLASH_DRIVER, str(scene), str(steps)], threads, out_dir)
    driver = json.loads((out_dir / DRIVER_RESULT).read_text())
    t_end = float(driver["t_end"])
    return Measurement(SPLISHSPLASH, threads, int(driver["fluid"]) + int(driver["boundary"]), int(driver["fluid"]),
                       int(driver["steps"]), float(driver["loop_seconds"]), t_end - float(driver["t_start"]), t_end)


def mpsval_particle_counts(preset: str, dx: float) -> tuple[int, int]:
    """(all particles, fluid particles) of mpsval's dam break with this preset, whose kernel radius sets the wall depth."""
    from mpsval.cases import build
    from mpsval.cases.builtin import builtin_case
    from mpsval.cases.geometry import wall_layers
    from mpsval.method.options import method_options

    particles = build(builtin_case(CASE), dx, wall_layers(method_options(preset).re_max_over_l0))
    return particles.n, particles.n_fluid


def run_mpsval(preset: str, solver: str, threads: int, steps: int, dx: float, fluid_particles: int) -> Measurement:
    benchmarks = str(Path(__file__).resolve().parent)
    if benchmarks not in sys.path:
        sys.path.insert(0, benchmarks)
    from solver import run

    # from the first step, as PySPH's loop is timed
    result = run(solver, threads, steps, dx, warmup=0, preset=preset)
    if result["error"]:
        raise SystemExit(f"mpsval ({preset}) failed after {result['steps']} steps: {result['error']}")
    n, done = int(result["n"]), int(result["steps"])
    return Measurement(f"mpsval {preset}", threads, n, fluid_particles, done, float(result["us"]) * done * n / 1e6,
                       done / float(result["steps_per_simulated_s"]), float(result["time"]))


def check_particle_count(peer: Measurement, mpsval_particles: dict[str, int], option: str) -> None:
    for preset, particles in mpsval_particles.items():
        mismatch = abs(peer.particles - particles) / particles
        if mismatch > MAX_COUNT_MISMATCH:
            raise SystemExit(f"particle counts differ by {mismatch:.0%} ({peer.code} {peer.particles}, mpsval {preset} "
                             f"{particles}), more than {MAX_COUNT_MISMATCH:.0%}: pick another {option}")


def ratios_of(rows: list[Measurement]) -> list[Ratio]:
    """Each mpsval run over each peer run at the same thread count."""
    peers = [r for r in rows if r.code in PEERS]
    return [Ratio(mine, peer) for mine in rows if mine.code not in PEERS for peer in peers if peer.threads == mine.threads]


def _print_table(rows: list[Measurement]) -> None:
    code_width = max(len(r.code) for r in rows) + 2
    columns: list[tuple[str, int, str, Callable[[Measurement], float]]] = [
        ("thr", 4, "d", lambda r: r.threads),
        ("particles", 10, "d", lambda r: r.particles),
        ("fluid", 7, "d", lambda r: r.fluid_particles),
        ("steps", 6, "d", lambda r: r.steps),
        ("loop s", 8, ".2f", lambda r: r.loop_seconds),
        ("us/p-step", 10, ".2f", lambda r: r.us_per_particle_step),
        ("us/fluid-p", 11, ".2f", lambda r: r.us_per_fluid_particle_step),
        ("wall s/sim s", 13, ".1f", lambda r: r.wall_seconds_per_simulated_second),
        ("steps/sim s", 12, ".0f", lambda r: r.steps_per_simulated_second),
        ("sim s", 8, ".4f", lambda r: r.simulated_seconds),
    ]
    header = f"{'code':<{code_width}}" + "".join(f"{title:>{width}}" for title, width, _, _ in columns)
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r.code:<{code_width}}" + "".join(f"{value(r):>{width}{form}}" for _, width, form, value in columns))


def _print_ratios(ratios: list[Ratio]) -> None:
    mine_width = max(len(q.mpsval.code) for q in ratios) + 2
    peer_width = max(len(q.peer.code) for q in ratios) + 2
    header = f"{'mpsval':<{mine_width}}{'peer':<{peer_width}}{'thr':>4}{'per particle-step':>19}{'per simulated s':>17}"
    print(header)
    print("-" * len(header))
    for q in ratios:
        print(f"{q.mpsval.code:<{mine_width}}{q.peer.code:<{peer_width}}{q.mpsval.threads:>4}"
              f"{q.per_particle_step:>19.2f}{q.per_simulated_second:>17.2f}")
    print("(ratio mpsval / peer of us per particle-step and of wall s per simulated s; below 1: mpsval is cheaper)")


def _ratio_columns(peer: str) -> tuple[str, str]:
    name = peer.lower().replace(" ", "_")
    return f"ratio_per_particle_step_vs_{name}", f"ratio_per_simulated_second_vs_{name}"


def _write_csv(path: Path, rows: list[Measurement], ratios: list[Ratio]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fields = [*asdict(rows[0]).keys(), *DERIVED, *(column for peer in PEERS for column in _ratio_columns(peer))]
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        for r in rows:
            line = {**asdict(r), **{name: getattr(r, name) for name in DERIVED}}
            for q in ratios:
                if q.mpsval is r:
                    line.update(zip(_ratio_columns(q.peer.code), (q.per_particle_step, q.per_simulated_second),
                                    strict=True))
            writer.writerow(line)


DRIVERS = {PYSPH_DRIVER: _drive_pysph, SPLISHSPLASH_DRIVER: _drive_splishsplash}


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] and argv[0] in DRIVERS:
        DRIVERS[argv[0]](argv[1:])
        return
    # before mpsval is imported: it reads OMP_* when it loads
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1000, help="time steps for each code and thread count")
    parser.add_argument("--threads", default="1,2", help="comma-separated OpenMP thread counts")
    parser.add_argument("--mpsval-presets", default="cmps-hs,cmps-hs-hl-wc-asym-vp-shift", help="comma-separated mpsval presets")
    parser.add_argument("--mpsval-solver", default="amg", help="mpsval PPE solver (default amg, mpsval's default)")
    parser.add_argument("--mpsval-dx", type=float, default=0.005)
    parser.add_argument("--pysph-dx", type=float, default=0.0175,
                        help="PySPH particle spacing, chosen to match mpsval's particle count")
    parser.add_argument("--splishsplash-radius", type=float, default=0.00225,
                        help="SPlisHSPlasH particle radius, chosen to match mpsval's particle count")
    parser.add_argument("--peer-python", type=Path, default=ROOT / ".venv-peer" / "bin" / "python")
    parser.add_argument("--work-dir", type=Path, default=ROOT / "build" / "peer")
    parser.add_argument("--csv", type=Path, default=ROOT / "reports" / "bench" / "peer.csv")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be at least 1")
    if not args.peer_python.exists():
        parser.error(f"{args.peer_python} is missing: run `make bench-peer`, which builds the peer venv (PySPH, SPlisHSPlasH)")
    # absolute, since each peer runs in its work directory; not resolved, which would follow the venv's
    # python symlink out of the venv
    peer_python: Path = args.peer_python.absolute()
    thread_counts = [int(t) for t in args.threads.split(",")]
    presets = args.mpsval_presets.split(",")
    work_dir: Path = args.work_dir.resolve()
    mpsval_counts = {preset: mpsval_particle_counts(preset, args.mpsval_dx) for preset in presets}
    mpsval_particles = {preset: particles for preset, (particles, _) in mpsval_counts.items()}
    peers: list[tuple[str, str, Callable[[int], Measurement]]] = [
        (PYSPH, "--pysph-dx",
         lambda threads: run_pysph(peer_python, threads, args.steps, args.pysph_dx, work_dir / f"pysph-{threads}t")),
        (SPLISHSPLASH, "--splishsplash-radius",
         lambda threads: run_splishsplash(peer_python, threads, args.steps, args.splishsplash_radius,
                                          work_dir / f"splishsplash-{threads}t")),
    ]

    print(f"warm-up: PySPH compiles its generated code (dx = {args.pysph_dx} m, 1 step)", flush=True)
    run_pysph(peer_python, 1, 1, args.pysph_dx, work_dir / "warmup")

    rows: list[Measurement] = []
    for threads in thread_counts:
        for name, option, measure in peers:
            print(f"{threads} thread(s): {name}, {args.steps} steps ...", flush=True)
            rows.append(measure(threads))
            check_particle_count(rows[-1], mpsval_particles, option)
            if rows[-1].steps != args.steps:
                print(f"note: {name} stopped at its end time after {rows[-1].steps} steps", flush=True)
        for preset in presets:
            print(f"{threads} thread(s): mpsval {preset}, {args.steps} steps ...", flush=True)
            rows.append(run_mpsval(preset, args.mpsval_solver, threads, args.steps, args.mpsval_dx, mpsval_counts[preset][1]))
    ratios = ratios_of(rows)

    print()
    print(f"2-D dam break at equal OpenMP threads, OMP_WAIT_POLICY={os.environ['OMP_WAIT_POLICY']}, wall clock of the "
          f"time loop only")
    print(f"mpsval: Lobovsky, PPE {args.mpsval_solver}, dx = {args.mpsval_dx} m;  PySPH: dam_break_2d example, "
          f"dx = {args.pysph_dx} m;  SPlisHSPlasH: Lobovsky tank and column, r = {args.splishsplash_radius} m, "
          f"boundary particles")
    _print_table(rows)
    print()
    _print_ratios(ratios)
    _write_csv(args.csv, rows, ratios)
    print(f"written: {args.csv}")


if __name__ == "__main__":
    main()
