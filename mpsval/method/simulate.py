"""simulate(): a case run in memory, with its gauge series, snapshots and step statistics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpsval.cases import Case
from mpsval.method.options import MethodOptions, resolve
from mpsval.method.probes import GaugeReadings
from mpsval.method.schedule import OutputSchedule, StepSchedule
from mpsval.method.step import Simulation, StepStats


@dataclass
class Snapshot:
    step: int
    time: float
    pos: np.ndarray
    vel: np.ndarray
    p: np.ndarray
    number_density: np.ndarray
    free_surface: np.ndarray
    active: np.ndarray  # False for a fluid particle taken out of the flow (on_leave = deactivate)


def snapshot(sim: Simulation) -> Snapshot:
    part = sim.particles
    active = np.ones(part.n, dtype=bool)
    active[:sim.particles.n_fluid] = ~sim.inactive
    return Snapshot(sim.step_index, sim.time, part.pos.copy(), part.vel.copy(), part.p.copy(),
                    sim.number_density.copy(), sim.free_surface.copy(), active)


@dataclass
class SimulationResult:
    """What simulate() returns: probe series (every step), snapshots, per-step statistics."""

    case: Case
    options: MethodOptions
    dx: float
    kind: np.ndarray
    ids: np.ndarray
    probe_names: tuple[str, ...]
    times: np.ndarray
    pressure: np.ndarray  # (steps, stations), rule mean-within-radius
    pressure_nearest_wall: np.ndarray
    n_fluid_within_radius: np.ndarray  # (steps, stations): fluid particles the gauge averaged; 0: dry
    nearest_wall: np.ndarray  # index of the wall particle nearest each gauge
    snapshots: list[Snapshot]
    stats: list[StepStats]

    def probe(self, name: str) -> np.ndarray:
        return self.pressure[:, self.probe_names.index(name)]

    def seconds(self) -> dict[str, float]:
        total: dict[str, float] = {}
        for s in self.stats:
            for key, value in s.seconds.items():
                total[key] = total.get(key, 0.0) + value
        return total


class _Recorder:
    """Collects gauge readings every step and snapshots when due."""

    def __init__(self, sim: Simulation):
        self.snapshots = [snapshot(sim)]
        self.times: list[float] = []
        self.readings: list[GaugeReadings] = []
        self.stats: list[StepStats] = []

    def __call__(self, sim: Simulation, stats: StepStats, snapshot_due: bool) -> None:
        self.stats.append(stats)
        self.readings.append(sim.sample_probes())
        self.times.append(sim.time)
        if snapshot_due:
            self.snapshots.append(snapshot(sim))

    def series(self, stations: int) -> GaugeReadings:
        """Every step's readings, each field over (steps, stations) (explicit: a case may have no gauge)."""
        def field(name: str, dtype) -> np.ndarray:
            return np.array([getattr(r, name) for r in self.readings], dtype=dtype).reshape(len(self.readings),
                                                                                            stations)

        return GaugeReadings(field("pressure", np.float64), field("pressure_nearest_wall", np.float64),
                             field("n_fluid_within_radius", np.int64))


def simulate(case: Case, method: str | MethodOptions | None = None, dx: float | None = None,
             t_end: float | None = None, options: dict | None = None, snapshot_every: int | None = None,
             max_steps: int | None = None, progress=None) -> SimulationResult:
    """Runs a case in memory.

    ``method`` is a preset name (mps, cmps, cmps-sbv, cmps-hs; default: the case's own method),
    which the case's ``[options]`` and then ``options`` refine, or MethodOptions used as given
    (with ``options`` over them). Snapshots are taken every ``snapshot_every`` steps, or, by
    default, at the first step at or after each multiple of the case's output interval, and
    after the last step. ``progress`` is called with (simulation, stats) after every step.
    A fluid particle leaving the domain is handled as the case's ``on_leave`` says.
    """
    opts, dx, t_end = resolve(case, method, dx, t_end, options)
    sim = Simulation(case, opts, dx)
    schedule = StepSchedule(snapshot_every) if snapshot_every else OutputSchedule(case.output_interval)
    recorder = _Recorder(sim)
    observers = [recorder] if progress is None else [recorder, lambda s, stats, _: progress(s, stats)]
    sim.advance(t_end, schedule, observers, max_steps=max_steps)
    return SimulationResult(case, opts, dx, sim.particles.kind.copy(), sim.particles.ids.copy(), sim.probes.names,
                            np.array(recorder.times), *recorder.series(len(sim.probes.names)),
                            sim.probes.nearest_wall.copy(), recorder.snapshots, recorder.stats)
