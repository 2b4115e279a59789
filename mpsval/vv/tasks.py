"""One run of the V&V campaign (a task): a built-in case at one preset and resolution, run through
simulate() into its own archive (mpsval.io.task_archive), and read back as a :class:`RunRecord`
from which the validation metrics are computed.

A run whose archive exists with the same key is reused, not repeated. The key is the SHA-256 of
the resolved case file, the method options, dx, t_end, the step limit, the mpsval version and the
solver fingerprint (mpsval.io.provenance.solver_fingerprint: the method, kernels and case-builder
sources). So an interrupted campaign resumes, a finished one reruns nothing, and a change of the
solver or of a case reruns exactly the runs it affects. A failed run (SimulationError: a NaN, a
particle lost) is archived with its error, and reused like a complete one: the same code fails the
same way.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from mpsval.cases import Case
from mpsval.cases.builtin import builtin_case
from mpsval.cases.schema import case_to_toml
from mpsval.io import task_archive as ta
from mpsval.io.provenance import solver_fingerprint
from mpsval.kernels import compiled as fk
from mpsval.kernels.constants import KIND_DUMMY, KIND_FLUID, KIND_WALL
from mpsval.method.energy import bed_potential_energy, energy_units, particle_mass
from mpsval.method.options import resolve
from mpsval.method.simulate import SimulationResult, simulate
from mpsval.method.step import SimulationError
from mpsval.version import __version__

RUNS_DIR = "runs"


@dataclass(frozen=True)
class Task:
    """One campaign run: a built-in case, a preset, the particle spacing and end time."""

    case: str
    preset: str
    dx: float
    t_end: float
    max_steps: int | None = None

    @property
    def archive(self) -> Path:
        """Its archive, relative to the campaign directory."""
        return Path(RUNS_DIR) / self.case / self.preset / f"dx{self.dx * 1000:.4g}mm.nc"

    def key(self) -> str:
        case = builtin_case(self.case)
        options, dx, t_end = resolve(case, self.preset, self.dx, self.t_end, None)
        decided_by = {"case": case_to_toml(case), "options": options.to_dict(), "dx": dx, "t_end": t_end,
                      "max_steps": self.max_steps, "version": __version__, "solver": solver_fingerprint()}
        return hashlib.sha256(json.dumps(decided_by, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class TaskOutcome:
    """What a finished task reports to the campaign."""

    task: Task
    status: str
    wall_seconds: float
    reused: bool


class Measurements:
    """The case's per-step measurements, a progress observer of simulate(): ``measure(sim)``
    returns a sequence of floats (one row of ``sample``) or None (no sample this step)."""

    def __init__(self, measure: Callable | None):
        self.measure = measure
        self.rows: list[np.ndarray] = []

    def __call__(self, sim, stats) -> None:
        if self.measure is not None:
            row = self.measure(sim)
            if row is not None:
                self.rows.append(np.hstack(row).astype(np.float64))

    def array(self) -> np.ndarray:
        return np.array(self.rows) if self.rows else np.zeros((0, 0))


def run_task(task: Task, campaign_dir: Path, measure: Callable[[Case, float], Callable | None],
             threads: int | None = None) -> TaskOutcome:
    """Runs ``task`` into ``campaign_dir / task.archive`` unless an archive with its key is there."""
    path = Path(campaign_dir) / task.archive
    key = task.key()
    existing = ta.task_attributes(path)
    if existing is not None and existing.get(ta.KEY) == key:
        return TaskOutcome(task, str(existing["status"]), float(existing["wall_seconds"]), True)
    if threads is not None:
        fk.set_threads(threads)
    case = builtin_case(task.case)
    measurements = Measurements(measure(case, task.dx))
    start = time.perf_counter()
    try:
        result = simulate(case, task.preset, task.dx, task.t_end, max_steps=task.max_steps, progress=measurements)
        dataset, status = _dataset(result, measurements.array()), ta.COMPLETE
    except SimulationError as error:
        dataset, status = xr.Dataset(), f"failed: {error}"
    seconds = time.perf_counter() - start
    steps = int(dataset.sizes.get("time", 0))
    ta.write_task_archive(path, dataset, {
        **{k: v for k, v in asdict(task).items() if v is not None}, "rho": case.rho, "status": status,
        "wall_seconds": seconds, "steps": steps, "worker": f"{socket.gethostname()} pid {os.getpid()}",
        "omp_threads_of_run": fk.threads()[1], ta.KEY: key})
    return TaskOutcome(task, status, seconds, False)


def _dataset(result: SimulationResult, samples: np.ndarray) -> xr.Dataset:
    gauges = result.case.gauges
    snaps = result.snapshots
    last = snaps[-1]
    nearest_z = last.pos[result.nearest_wall, -1] if len(gauges) else np.zeros(0)
    kinds = {"flag_values": np.array([KIND_FLUID, KIND_WALL, KIND_DUMMY], dtype=np.int8),
             "flag_meanings": "fluid wall dummy"}
    return xr.Dataset({
        "pressure": (("time", "gauge"), result.pressure, {"units": "Pa", "long_name": "gauge pressure"}),
        "pressure_nearest_wall": (("time", "gauge"), result.pressure_nearest_wall,
                                  {"units": "Pa", "long_name": "pressure of the wall particle nearest the gauge"}),
        "gauge_x": ("gauge", np.array([g.position[0] for g in gauges], dtype=np.float64), {"units": "m"}),
        "gauge_z": ("gauge", np.array([g.position[-1] for g in gauges], dtype=np.float64), {"units": "m"}),
        "nearest_wall_z": ("gauge", np.asarray(nearest_z, dtype=np.float64), {"units": "m"}),
        "sample": (("sample", "component"), samples, {"long_name": "the case's per-step measurements"}),
        "snapshot_x": (("snapshot", "particle"), np.array([s.pos[:, 0] for s in snaps]), {"units": "m"}),
        # a 3-D run's y too, so that the report can draw a slab of it
        **({"snapshot_y": (("snapshot", "particle"), np.array([s.pos[:, 1] for s in snaps]), {"units": "m"})}
           if last.pos.shape[1] == 3 else {}),
        "snapshot_z": (("snapshot", "particle"), np.array([s.pos[:, -1] for s in snaps]), {"units": "m"}),
        "snapshot_u": (("snapshot", "particle"), np.array([s.vel[:, 0] for s in snaps]), {"units": "m s-1"}),
        "snapshot_w": (("snapshot", "particle"), np.array([s.vel[:, -1] for s in snaps]), {"units": "m s-1"}),
        "snapshot_p": (("snapshot", "particle"), np.array([s.p for s in snaps]), {"units": "Pa"}),
        "snapshot_active": (("snapshot", "particle"), np.array([s.active for s in snaps], dtype=np.int8),
                            {"long_name": "1: a solid particle or a fluid particle still in the flow"}),
        "kind": ("particle", result.kind.astype(np.int8), kinds),
        **_energy_budget(result),
    }, coords={"time": ("time", result.times, {"units": "s"}), "gauge": [g.name for g in gauges],
               "snapshot_time": ("snapshot", np.array([s.time for s in snaps]), {"units": "s"})}
    ).merge(result.wall_dataset().drop_vars("time", errors="ignore"))


def _energy_budget(result: SimulationResult) -> dict:
    """The energy series of every step (mpsval.method.energy) and the run's energy scale, the
    initial potential energy of the fluid above its bed."""
    initial = result.snapshots[0].pos[result.kind == KIND_FLUID]
    dim = initial.shape[1]
    units = energy_units(dim)
    series = {name: ("time", np.array([getattr(s, name) for s in result.stats], dtype=np.float64),
                     {"units": units, "long_name": long_name})
              for name, long_name in (("kinetic_energy", "kinetic energy of the active fluid"),
                                      ("potential_energy", "potential energy of the active fluid, 0 at the start"),
                                      ("wall_work", "work done on the fluid by the solids since the start"))}
    scale = bed_potential_energy(initial, np.array(result.case.gravity[:dim], dtype=np.float64),
                                 particle_mass(result.case.rho, result.dx, dim), result.dx)
    return series | {"energy_scale": ((), scale, {"units": units, "long_name": "initial potential energy of the "
                                                  "fluid above its bed (lowest fluid particle less dx/2)"})}


@dataclass
class RunRecord:
    """A task archive as the metrics read it."""

    case: Case
    preset: str
    dx: float
    status: str
    wall_seconds: float
    times: np.ndarray
    gauges: tuple[str, ...]
    pressure: np.ndarray
    pressure_nearest_wall: np.ndarray
    nearest_wall_z: np.ndarray
    samples: np.ndarray
    final_pos: np.ndarray
    final_vel: np.ndarray
    final_fluid: np.ndarray
    #: the task archive the record was read from (None for a record built in memory)
    archive: Path | None = None

    def probe(self, name: str) -> np.ndarray:
        return self.pressure[:, self.gauges.index(name)]

    def fluid_snapshots(self) -> Iterator[tuple[float, np.ndarray]]:
        """Each snapshot of the archive, in order: its time and the positions, rows (x, z) or (x, y, z),
        of its fluid particles still in the flow; none without an archive or for a failed run."""
        if self.archive is None or not self.complete:
            return
        with xr.open_dataset(self.archive, engine=ta.ENGINE) as ds:
            fluid = ds.kind.values == KIND_FLUID
            axes = [a for a in ("snapshot_x", "snapshot_y", "snapshot_z") if a in ds]
            for k, instant in enumerate(ds.snapshot_time.values):
                snapshot = ds.isel(snapshot=k)
                shown = fluid & (snapshot.snapshot_active.values == 1)
                yield float(instant), np.stack([snapshot[a].values[shown] for a in axes], axis=1).astype(np.float64)

    @property
    def complete(self) -> bool:
        return self.status == ta.COMPLETE

    @classmethod
    def read(cls, path: Path) -> RunRecord:
        ds = ta.read_task_archive(path)
        head = (builtin_case(ds.attrs["case"]), str(ds.attrs["preset"]), float(ds.attrs["dx"]),
                str(ds.attrs["status"]), float(ds.attrs["wall_seconds"]))
        if head[3] != ta.COMPLETE:  # a failed run's archive holds its status only
            empty = np.zeros((0, 0))
            return cls(*head, np.zeros(0), (), empty, empty, np.zeros(0), empty, empty, empty,
                       np.zeros(0, dtype=bool), Path(path))
        last = ds.isel(snapshot=-1)
        return cls(*head, ds.time.values, tuple(str(g) for g in ds.gauge.values), ds.pressure.values,
                   ds.pressure_nearest_wall.values, ds.nearest_wall_z.values, ds.sample.values,
                   np.stack([last.snapshot_x.values, last.snapshot_z.values], axis=1).astype(np.float64),
                   np.stack([last.snapshot_u.values, last.snapshot_w.values], axis=1).astype(np.float64),
                   (ds.kind.values == KIND_FLUID) & (last.snapshot_active.values == 1), Path(path))
