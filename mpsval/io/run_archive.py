"""The run archive (DESIGN §4): one directory per run, written so that a crash never loses a
completed snapshot.

- ``particles.nc``: CF trajectory, dims time (unlimited) x particle, float32 snapshots (zlib 1 +
  shuffle, chunks (1, N)); ``mpsval_last_complete_snapshot`` is updated before every sync() and
  readers trust only that many records.
- ``probes.nc``: CF timeSeries, dims time (unlimited) x station, every step; rows are buffered and
  written with each snapshot; ``mpsval_complete_records`` plays the same role.
- ``checkpoints/``: float64 full state (npz) written to a temporary file, fsync'd, renamed.
- ``case.toml`` (the resolved case), ``run.json`` (argv, versions, git commit, status), ``mpsval.log``.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import netCDF4
import numpy as np
import xarray as xr

from mpsval.cases import SAMPLING_DESCRIPTION, SAMPLING_RULE
from mpsval.io.provenance import global_attributes, provenance
from mpsval.kernels.constants import KIND_DUMMY, KIND_FLUID, KIND_WALL

PARTICLES, PROBES, CASE, RUN, LOG, CHECKPOINTS = ("particles.nc", "probes.nc", "case.toml", "run.json",
                                                 "mpsval.log", "checkpoints")
LAST_COMPLETE = "mpsval_last_complete_snapshot"
COMPLETE_RECORDS = "mpsval_complete_records"
STATISTICS = "step_statistics"
TIME_UNITS = "seconds since 1970-01-01 00:00:00"
TIME_COMMENT = "simulated time since the start of the run; the epoch is nominal"
KEEP_CHECKPOINTS = 2


class ArchiveError(RuntimeError):
    """A run directory that cannot be written, read or resumed."""


def _compressed(dataset, name, dtype, dims, chunks, **attrs):
    variable = dataset.createVariable(name, dtype, dims, zlib=True, complevel=1, shuffle=True, chunksizes=chunks)
    variable.setncatts(attrs)
    return variable


def _time_variable(dataset):
    time = dataset.createVariable("time", "f8", ("time",))
    time.setncatts({"standard_name": "time", "long_name": "simulated time", "units": TIME_UNITS, "axis": "T",
                    "calendar": "standard", "units_metadata": "leap_seconds: none",
                    "comment": TIME_COMMENT})
    return time


def _write_atomically(path: Path, data: bytes) -> None:
    partial = path.with_name(path.name + ".part")
    with open(partial, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(partial, path)


def axis_names(dim: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names of the position and velocity variables: (x, z) and (u, w) in 2-D, z vertical."""
    return (("x", "z"), ("u", "w")) if dim == 2 else (("x", "y", "z"), ("u", "v", "w"))


class RunWriter:
    """Writes one run directory as the simulation proceeds."""

    def __init__(self, run_dir: Path, sim, attributes: dict, resume: dict | None = None):
        self.run_dir = Path(run_dir)
        self.sim = sim
        self.probe_rows: list[tuple] = []
        if resume is None:
            self.snapshots = 0
            self.records = 0
            self._create(attributes)
        else:
            self.snapshots = int(resume["snapshots"])
            self.records = int(resume["records"])
            self.particles = netCDF4.Dataset(self.run_dir / PARTICLES, "a")
            self.probes = netCDF4.Dataset(self.run_dir / PROBES, "a")
            self._mark_complete()

    def _create(self, attributes: dict) -> None:
        sim = self.sim
        part = sim.particles
        n, dim = part.n, part.dim
        (self.run_dir / CHECKPOINTS).mkdir(parents=True, exist_ok=True)
        ds = self.particles = netCDF4.Dataset(self.run_dir / PARTICLES, "w", format="NETCDF4")
        ds.setncatts({**global_attributes(f"mpsval run: {sim.case.name}",
                                          f"MPS particle snapshots of case {sim.case.name}: {sim.case.description}",
                                          attributes),
                      "featureType": "trajectory", LAST_COMPLETE: 0})
        ds.createDimension("time", None)
        ds.createDimension("particle", n)
        _time_variable(ds)
        ident = ds.createVariable("particle", "i8", ("particle",))
        ident.setncatts({"long_name": "particle id", "cf_role": "trajectory_id"})
        ident[:] = part.ids
        kind = ds.createVariable("kind", "i1", ("particle",))
        kind.setncatts({"long_name": "particle kind", "flag_values": np.array([KIND_FLUID, KIND_WALL, KIND_DUMMY], "i1"),
                        "flag_meanings": "fluid wall dummy"})
        kind[:] = part.kind
        step = ds.createVariable("step", "i8", ("time",))
        step.setncatts({"long_name": "time step number"})
        chunks = (1, n)
        names, velocities = axis_names(dim)
        coordinates = " ".join(("time", "step") + names)
        for name in names:
            _compressed(ds, name, "f4", ("time", "particle"), chunks, long_name=f"{name} position of the particle",
                        units="m")
        for name in velocities:
            _compressed(ds, name, "f4", ("time", "particle"), chunks, long_name=f"{name} velocity component",
                        units="m s-1", coordinates=coordinates)
        _compressed(ds, "p", "f4", ("time", "particle"), chunks, long_name="pressure", units="Pa",
                    standard_name="sea_water_pressure_due_to_sea_water", coordinates=coordinates)
        _compressed(ds, "n", "f4", ("time", "particle"), chunks, long_name="particle number density (Eq. 8)",
                    units="1", coordinates=coordinates)
        fs = _compressed(ds, "free_surface", "i1", ("time", "particle"), chunks, long_name="free-surface flag",
                         coordinates=coordinates)
        fs.setncatts({"flag_values": np.array([0, 1], "i1"), "flag_meanings": "interior free_surface"})

        pr = self.probes = netCDF4.Dataset(self.run_dir / PROBES, "w", format="NETCDF4")
        pr.setncatts({**global_attributes(f"mpsval run: {sim.case.name} (gauges)",
                                          f"Pressure at the gauges of case {sim.case.name}, every time step",
                                          attributes),
                      "featureType": "timeSeries", COMPLETE_RECORDS: 0,
                      "sampling_rule": SAMPLING_RULE, "sampling_description": SAMPLING_DESCRIPTION})
        pr.createDimension("time", None)
        stations = len(sim.probes.names)
        pr.createDimension("station", stations)
        _time_variable(pr)
        station = pr.createVariable("station_name", str, ("station",))
        station.setncatts({"long_name": "gauge name", "cf_role": "timeseries_id"})
        for k, name in enumerate(sim.probes.names):
            station[k] = name
        for axis, name in enumerate(names):
            coord = pr.createVariable(f"station_{name}", "f8", ("station",))
            coord.setncatts({"long_name": f"{name} position of the gauge", "units": "m"})
            coord[:] = sim.probes.points[:, axis] if stations else []
        radius = pr.createVariable("sampling_radius", "f8", ("station",))
        radius.setncatts({"long_name": "radius of the mean-within-radius sampling", "units": "m"})
        radius[:] = sim.probes.radius
        coords = " ".join(f"station_{name}" for name in names)
        for name, long_name in (("pressure", f"gauge pressure ({SAMPLING_RULE})"),
                                ("pressure_nearest_wall", "pressure of the wall particle nearest to the gauge")):
            var = pr.createVariable(name, "f8", ("time", "station"), zlib=True, complevel=1, shuffle=True)
            var.setncatts({"long_name": long_name, "units": "Pa", "coordinates": f"time step {coords}",
                           "standard_name": "sea_water_pressure_due_to_sea_water"})
        step = pr.createVariable("step", "i8", ("time",))
        step.long_name = "time step number"
        # per-step solver statistics live in a group: they are not gauge time series
        stats = pr.createGroup(STATISTICS)
        for name, dtype, long_name, units in (("dt", "f8", "time step", "s"),
                                              ("ppe_iterations", "i8", "PPE solver iterations", None),
                                              ("ppe_residual", "f8", "relative PPE residual", "1"),
                                              ("n_free_surface", "i8", "fluid particles on the free surface", None),
                                              ("n_inactive", "i8", "fluid particles deactivated after leaving the domain", None)):
            var = stats.createVariable(name, dtype, ("time",))
            var.long_name = long_name
            if units:
                var.units = units

    def snapshot(self) -> None:
        """Writes the current state as the next snapshot, flushes the probes and syncs."""
        sim, part, k = self.sim, self.sim.particles, self.snapshots
        ds = self.particles
        ds["time"][k] = sim.time
        ds["step"][k] = sim.step_index
        names, velocities = axis_names(part.dim)
        for axis, name in enumerate(names):
            ds[name][k, :] = part.pos[:, axis].astype(np.float32)
        for axis, name in enumerate(velocities):
            ds[name][k, :] = part.vel[:, axis].astype(np.float32)
        ds["p"][k, :] = part.p.astype(np.float32)
        ds["n"][k, :] = sim.number_density.astype(np.float32)
        ds["free_surface"][k, :] = sim.free_surface.astype(np.int8)
        self.snapshots = k + 1
        self._flush_probes()
        self._mark_complete()

    def probe(self, stats) -> None:
        mean, nearest = self.sim.sample_probes()
        self.probe_rows.append((stats.time, stats.step, stats.dt, stats.ppe_iterations, stats.ppe_residual,
                                stats.n_free_surface, int(self.sim.inactive.sum()), mean, nearest))

    def _flush_probes(self) -> None:
        if not self.probe_rows:
            return
        rows = self.probe_rows
        first, last = self.records, self.records + len(rows)
        pr = self.probes
        stats = pr[STATISTICS]
        for index, name in enumerate(("time", "step", "dt", "ppe_iterations", "ppe_residual", "n_free_surface",
                                      "n_inactive")):
            (pr if index < 2 else stats)[name][first:last] = np.array([row[index] for row in rows])
        if pr.dimensions["station"].size:
            pr["pressure"][first:last, :] = np.array([row[7] for row in rows])
            pr["pressure_nearest_wall"][first:last, :] = np.array([row[8] for row in rows])
        self.records = last
        self.probe_rows = []

    def _mark_complete(self) -> None:
        self.particles.setncattr(LAST_COMPLETE, self.snapshots)
        self.probes.setncattr(COMPLETE_RECORDS, self.records)
        self.particles.sync()
        self.probes.sync()

    def checkpoint(self, schedule_next_time: float) -> Path:
        """Full float64 state after the last snapshot; the two newest are kept."""
        state = self.sim.state()
        buffer = io.BytesIO()
        np.savez(buffer, **state, snapshots=self.snapshots, records=self.records, next_output=schedule_next_time)
        path = self.run_dir / CHECKPOINTS / f"state_{self.sim.step_index:010d}.npz"
        _write_atomically(path, buffer.getvalue())
        for old in sorted((self.run_dir / CHECKPOINTS).glob("state_*.npz"))[:-KEEP_CHECKPOINTS]:
            old.unlink()
        return path

    def close(self) -> None:
        for dataset in (self.particles, self.probes):
            if dataset.isopen():
                dataset.close()


def newest_checkpoint(run_dir: Path) -> dict:
    """The newest readable checkpoint of a run (as a dict of arrays and counts)."""
    paths = sorted((Path(run_dir) / CHECKPOINTS).glob("state_*.npz"), reverse=True)
    for path in paths:
        try:
            with np.load(path) as data:
                return {key: data[key] for key in data.files}
        except (OSError, ValueError, EOFError):
            continue
    raise ArchiveError(f"{run_dir} holds no readable checkpoint to resume from")


def write_run_json(run_dir: Path, status: str, extra: dict | None = None) -> None:
    path = Path(run_dir) / RUN
    record = json.loads(path.read_text()) if path.exists() else {"provenance": provenance(), "attempts": []}
    record["status"] = status
    record.update(extra or {})
    _write_atomically(path, (json.dumps(record, indent=2, sort_keys=True) + "\n").encode())


def open_particles(run_dir: Path) -> xr.Dataset:
    """particles.nc with only its completed snapshots."""
    ds = xr.open_dataset(Path(run_dir) / PARTICLES, engine="netcdf4", decode_times=False)
    return ds.isel(time=slice(0, int(ds.attrs[LAST_COMPLETE])))


def open_probes(run_dir: Path) -> xr.Dataset:
    """probes.nc with only its completed records, the per-step statistics merged in."""
    path = Path(run_dir) / PROBES
    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds, \
            xr.open_dataset(path, engine="netcdf4", decode_times=False, group=STATISTICS) as stats:
        merged = xr.merge([ds, stats.drop_vars("time", errors="ignore")], combine_attrs="override").load()
    return merged.isel(time=slice(0, int(merged.attrs[COMPLETE_RECORDS])))
