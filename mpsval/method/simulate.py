"""simulate(): a case run in memory, with its gauge series, snapshots and step statistics."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import xarray as xr

from mpsval.cases import AXES, SAMPLING_RULE, Case
from mpsval.method.options import MethodOptions, resolve
from mpsval.method.probes import GaugeReadings
from mpsval.method.schedule import OutputSchedule, StepSchedule
from mpsval.method.series import (
    GAUGE_SERIES,
    TIME_LONG_NAME,
    WALL_COORDINATES,
    WALL_LAYER,
    WALL_LEVEL,
    WALL_SERIES,
    statistics_variables,
)
from mpsval.method.step import Simulation, StepStats
from mpsval.method.wall_profile import WallProbe, WallReadings, stack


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
    #: the wall profile's gauges and its measures at every step (None: the case declares no wall profile)
    wall_probe: WallProbe | None = None
    wall: WallReadings | None = None

    def to_xarray(self) -> xr.Dataset:
        """The series of every step as probes.nc holds them (mpsval.method.series names and
        describes them): the gauge readings over (time, station), the solver statistics over time
        (all but n_inactive, which only the run archive records), with the coordinates time (float
        seconds since the start), step, station (the gauge names), station_x, station_y (3-D) and
        station_z (m);
        and the wall profile's measures (:meth:`wall_dataset`) where the case declares one."""
        readings = {name: (("time", "station"), getattr(self, name), _attributes(long_name, units))
                    for name, _, long_name, units in GAUGE_SERIES}
        held = {field.name for field in fields(StepStats)}
        dim = self.snapshots[0].pos.shape[1]
        statistics = {name: ("time", np.array([getattr(s, name) for s in self.stats], dtype=dtype),
                             _attributes(long_name, units))
                      for name, dtype, long_name, units in statistics_variables(dim) if name in held}
        positions = np.array([g.position for g in self.case.gauges], dtype=np.float64).reshape(len(self.probe_names), -1)
        coords = {"time": ("time", self.times, _attributes(TIME_LONG_NAME, "s")),
                  "step": ("time", np.array([s.step for s in self.stats], dtype=np.int64),
                           {"long_name": "time step number"}),
                  "station": ("station", list(self.probe_names), {"long_name": "gauge name"}),
                  **{f"station_{axis}": ("station", positions[:, k], _attributes(f"{axis} position of the gauge", "m"))
                     for k, axis in enumerate(AXES[dim])}}
        series = xr.Dataset(readings | statistics, coords=coords,
                            attrs={"mpsval_case": self.case.name, "mpsval_dx": self.dx, "sampling_rule": SAMPLING_RULE})
        return series if self.wall is None else xr.merge([series, self.wall_dataset()], combine_attrs="override")

    def wall_dataset(self) -> xr.Dataset:
        """The wall profile's measures of every step (mpsval.method.wall_profile defines them) over
        time and the coordinates wall_level (the gauges' z) and wall_layer (the layers' mid-heights),
        with the profile's declaration as attributes of wall_level; empty without a wall profile."""
        if self.wall is None:
            return xr.Dataset()
        return xr.Dataset({name: (("time",) + ((dim,) if dim else ()), getattr(self.wall, name),
                                  _attributes(long_name, units)) for name, _, dim, long_name, units in WALL_SERIES},
                          coords={"time": ("time", self.times, _attributes(TIME_LONG_NAME, "s")),
                                  **wall_coordinates(self.wall_probe, self.case.fluid_top())})

    def probe(self, name: str) -> xr.DataArray:
        """The reading of gauge ``name`` at every step (Pa, rule mean-within-radius) over its time
        coordinate (float seconds since the start); ``.values`` is the NumPy array."""
        if name not in self.probe_names:
            raise ValueError(f"no gauge {name!r}; the case's gauges: {', '.join(self.probe_names) or 'none'}")
        return self.to_xarray()["pressure"].sel(station=name)

    def seconds(self) -> dict[str, float]:
        total: dict[str, float] = {}
        for s in self.stats:
            for key, value in s.seconds.items():
                total[key] = total.get(key, 0.0) + value
        return total


def _attributes(long_name: str, units: str | None) -> dict[str, str]:
    return {"long_name": long_name} | ({"units": units} if units else {})


def wall_coordinates(probe: WallProbe, fluid_top: float) -> dict:
    """The coordinates wall_level and wall_layer (m), the declaration on wall_level."""
    values = {WALL_LEVEL: probe.levels, WALL_LAYER: probe.layers}
    return {name: (name, values[name], _attributes(long_name, "m")
                   | (probe.attributes(fluid_top) if name == WALL_LEVEL else {}))
            for name, long_name in WALL_COORDINATES}


class _Recorder:
    """Collects gauge readings every step and snapshots when due."""

    def __init__(self, sim: Simulation):
        self.snapshots = [snapshot(sim)]
        self.times: list[float] = []
        self.readings: list[GaugeReadings] = []
        self.wall: list[WallReadings] = []
        self.stats: list[StepStats] = []

    def __call__(self, sim: Simulation, stats: StepStats, snapshot_due: bool) -> None:
        self.stats.append(stats)
        self.readings.append(sim.sample_probes())
        if sim.wall_probe is not None:
            self.wall.append(sim.sample_wall())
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
                            sim.probes.nearest_wall.copy(), recorder.snapshots, recorder.stats, sim.wall_probe,
                            stack(recorder.wall, sim.wall_probe) if sim.wall_probe is not None else None)
