"""The run archive (layout: docs/design.md): one directory per run, written so that a crash
never loses a completed snapshot.

- ``particles.nc``: CF trajectory, dims time (unlimited) x particle, float32 snapshots (zlib 1 +
  shuffle, chunks (1, N)); ``mpsval_last_complete_snapshot`` is updated before every sync() and
  readers trust only that many records. ``output_time`` is the output time each snapshot was due
  for (a snapshot falls at the first step at or after it).
- ``probes.nc``: CF timeSeries, dims time (unlimited) x station, every step, and the per-step
  solver statistics in its group STATISTICS with the same time coordinate; rows are buffered and
  written with each snapshot; ``mpsval_complete_records`` plays the same role, and particles.nc
  keeps that count as it was when its last snapshot was marked complete
  (``mpsval_probe_records_at_last_snapshot``): readers trust the smaller of the two, so a run killed
  inside the probes' sync, whose count can reach the disk before the rows' data, shows no fill
  values as records. A case with a ``[wall_profile]`` adds the dims wall_level (the gauges' z) and
  wall_layer (the layers' mid-heights) and the wall's measures over time and them
  (mpsval.method.wall_profile), the declaration as attributes of wall_level.
- ``checkpoints/``: float64 full state (npz) written to a temporary file, fsync'd, renamed.
- ``case.toml`` (the resolved case; its sha256 is the archives' ``mpsval_case_sha256``),
  ``run.json`` (argv, versions, git commit, status with PID, host and heartbeat), ``mpsval.log``.
- ``run.lock``: flock'd by the one process writing the run, holding its PID and host;
  ``snapshot.lock``: held exclusively while a snapshot is written and shared by mpsval's readers.
  Both exist while the run's writer does: it removes them when it ends (a killed writer leaves
  them, and a stale run.lock is taken over).

What readers trust (:func:`trusted_digest` hashes exactly this): case.toml, the attributes of both
files and of their groups, the static variables, the first ``mpsval_last_complete_snapshot``
records of particles.nc and the first :func:`trusted_probe_records` records of probes.nc.

A full disk: a snapshot is written only when the file system has room for twice its
uncompressed size and HDF5's metadata (HDF5 running out of space in a sync can leave a file it
cannot read back), else the run stops with ENOSPC and the files as they were; a partial
checkpoint is removed, and run.json's status is rewritten in its own blocks when there is no room
for a copy.

A resumed run (from a checkpoint that may be older than the archive) recomputes the snapshots
the archive already holds without writing them, so nothing readers trust changes until it
completes its first new snapshot.

Live runs: HDF5 locks a file open for writing and makes every other opener fail. mpsval sets
``HDF5_USE_FILE_LOCKING=FALSE`` for its own processes (see mpsval/__init__.py), so a writer does
not lock and readers (mpsval info, plot, export-vtk, xarray) open a live run; the writer stays the
only one through run.lock, and mpsval's readers wait on snapshot.lock for a snapshot being written.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import io
import json
import os
import socket
import tempfile
import time as wallclock
from pathlib import Path

import netCDF4
import numpy as np
import xarray as xr

from mpsval.cases import AXES, SAMPLING_DESCRIPTION, SAMPLING_RULE, VELOCITY_COMPONENTS
from mpsval.io.provenance import global_attributes, provenance
from mpsval.kernels.constants import KIND_DUMMY, KIND_FLUID, KIND_WALL
from mpsval.method.probes import GaugeReadings
from mpsval.method.series import (
    FLUID_COUNT,
    GAUGE_SERIES,
    WALL_COORDINATES,
    WALL_LEVEL,
    WALL_SERIES,
    statistics_variables,
)
from mpsval.method.wall_profile import WallReadings, stack

PARTICLES, PROBES, CASE, RUN, LOG, CHECKPOINTS = ("particles.nc", "probes.nc", "case.toml", "run.json",
                                                 "mpsval.log", "checkpoints")
LOCK, SNAPSHOT_LOCK = "run.lock", "snapshot.lock"
LAST_COMPLETE = "mpsval_last_complete_snapshot"
COMPLETE_RECORDS = "mpsval_complete_records"
#: particles.nc: the probes' record count when its last complete snapshot was marked
RECORDS_AT_LAST_SNAPSHOT = "mpsval_probe_records_at_last_snapshot"
CASE_SHA256 = "mpsval_case_sha256"
STATISTICS = "step_statistics"
TIME_UNITS = "seconds since 1970-01-01 00:00:00"
TIME_COMMENT = "simulated time since the start of the run; the epoch is nominal"
KEEP_CHECKPOINTS = 2
#: bytes per particle of a snapshot, uncompressed: positions, velocities, p and n (float32), the flag
SNAPSHOT_BYTES_PER_PARTICLE = 4 * (2 * 3 + 2) + 1
#: room kept free beyond twice a snapshot for HDF5's metadata (chunk index, heaps) written with it
HDF5_METADATA_MARGIN = 64 * 1024
#: what a checkpoint must hold to be resumed from (besides the Simulation state)
CHECKPOINT_COUNTS = ("snapshots", "records", "next_output")
#: the per-step values of a probe row before the gauge readings (mpsval.method.probes.GaugeReadings,
#: each field a variable (time, station) of probes.nc): the first two are variables of
#: probes.nc, the others of its group STATISTICS, which has the time too (its coordinate)
ROW_SCALARS = ("time", "step", "dt", "ppe_iterations", "ppe_residual", "n_free_surface", "n_inactive",
               "kinetic_energy", "potential_energy", "wall_work")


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
    try:
        with open(partial, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(partial, path)
    except OSError:
        with contextlib.suppress(OSError):  # a partial file would only hold on to the space
            partial.unlink()
        raise


def _write_in_place(path: Path, data: bytes) -> None:
    """Overwrites a file in the blocks it already has (a full disk has none to give to a copy);
    not atomic: a crash during it leaves a file that readers report as unreadable."""
    fd = os.open(path, os.O_WRONLY)
    try:
        os.pwrite(fd, data, 0)
        os.ftruncate(fd, len(data))
        os.fsync(fd)
    finally:
        os.close(fd)


def axis_names(dim: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names of the position and velocity variables: (x, z) and (u, w) in 2-D, z vertical."""
    return AXES[dim], VELOCITY_COMPONENTS[dim]


class RunWriter:
    """Writes one run directory as the simulation proceeds.

    On resume the archive keeps the counts it already trusts (``trusted``: complete snapshots and
    records); the snapshots and probe rows the resumed run recomputes below them are not written
    again, and ``pending_attributes`` (the resume's history line, an extended t_end) are set when the
    first new snapshot is complete.
    """

    def __init__(self, run_dir: Path, sim, attributes: dict, resume: dict | None = None,
                 trusted: tuple[int, int] | None = None, pending_attributes: dict | None = None):
        self.run_dir = Path(run_dir)
        self.sim = sim
        self.probe_rows: list[tuple] = []
        self.particles = self.probes = None
        self.pending_attributes = dict(pending_attributes or {})
        if resume is None:
            self.snapshots = self.records = 0
            self.trusted_snapshots = 0
            self._create(attributes)
        else:
            self.snapshots = int(resume["snapshots"])
            self.records = int(resume["records"])
            # only the snapshot count: probe rows past the last complete snapshot are rewritten
            # (see _flush_probes)
            self.trusted_snapshots = trusted[0]

    def _open(self) -> None:
        """Opens the archive for appending: only when the first new snapshot is written, so
        that a resume that fails before leaves the files as they were."""
        if self.particles is None:
            self.particles = netCDF4.Dataset(self.run_dir / PARTICLES, "a")
            self.probes = netCDF4.Dataset(self.run_dir / PROBES, "a")

    def _create(self, attributes: dict) -> None:
        sim = self.sim
        part = sim.particles
        n, dim = part.n, part.dim
        (self.run_dir / CHECKPOINTS).mkdir(parents=True, exist_ok=True)
        ds = self.particles = netCDF4.Dataset(self.run_dir / PARTICLES, "w", format="NETCDF4")
        ds.setncatts({**global_attributes(f"mpsval run: {sim.case.name}",
                                          f"MPS particle snapshots of case {sim.case.name}: {sim.case.description}",
                                          attributes),
                      "featureType": "trajectory", LAST_COMPLETE: 0, RECORDS_AT_LAST_SNAPSHOT: 0})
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
        due = ds.createVariable("output_time", "f8", ("time",))
        due.setncatts({"long_name": "output time the snapshot was due for (it falls at the first step at or after it)",
                       "units": "s"})
        chunks = (1, n)
        names, velocities = axis_names(dim)
        coordinates = " ".join(("time", "step", "output_time") + names)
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
        for name, dtype, long_name, units in GAUGE_SERIES:
            var = pr.createVariable(name, dtype, ("time", "station"), zlib=True, complevel=1, shuffle=True)
            var.setncatts({"long_name": long_name, "coordinates": f"time step {coords}"})
            if units == "Pa":
                var.setncatts({"units": units, "standard_name": "sea_water_pressure_due_to_sea_water"})
        step = pr.createVariable("step", "i8", ("time",))
        step.long_name = "time step number"
        # per-step solver statistics live in a group: they are not gauge time series
        stats = pr.createGroup(STATISTICS)
        _time_variable(stats)
        for name, dtype, long_name, units in statistics_variables(dim):
            var = stats.createVariable(name, dtype, ("time",))
            var.long_name = long_name
            if units:
                var.units = units
        if sim.wall_probe is not None:
            self._create_wall_variables(pr)

    def _create_wall_variables(self, wall) -> None:
        probe = self.sim.wall_probe
        for (name, long_name), values in zip(WALL_COORDINATES, (probe.levels, probe.layers), strict=True):
            wall.createDimension(name, len(values))
            coord = wall.createVariable(name, "f8", (name,))
            coord.setncatts({"long_name": long_name, "units": "m", "axis": "Z", "positive": "up"})
            coord[:] = values
        wall[WALL_LEVEL].setncatts(probe.attributes(self.sim.case.fluid_top()))
        for name, dtype, dim, long_name, units in WALL_SERIES:
            var = wall.createVariable(name, dtype, ("time",) + ((dim,) if dim else ()), zlib=True, complevel=1,
                                      shuffle=True)
            var.setncatts({"long_name": long_name} | ({"units": units} if units else {}))

    def snapshot(self, output_time: float) -> None:
        """Writes the current state as the next snapshot, flushes the probes and syncs; a
        snapshot the archive already holds (a resumed run catching up) is not written again."""
        k = self.snapshots
        self.snapshots = k + 1
        if k < self.trusted_snapshots:
            # every probe row up to this snapshot was committed with it (probes before particles)
            self.records += len(self.probe_rows)
            self.probe_rows = []
            return
        self._require_space()
        with snapshot_lock(self.run_dir, exclusive=True):
            try:
                self._open()
                self._write_snapshot(k, output_time)
                self._flush_probes()
                self._mark_complete()
            except RuntimeError as error:  # netCDF4's name for HDF5's write errors, ENOSPC among them
                raise write_error(self.run_dir, error, self._space_needed()) from error

    def _snapshot_bytes(self) -> int:
        """An upper bound of what the next snapshot adds: its fields and probe rows uncompressed."""
        probe = self.sim.wall_probe
        wall = 0 if probe is None else sum(int(np.prod(probe.shape_of(dim))) for _, _, dim, _, _ in WALL_SERIES)
        row = 8 * (len(ROW_SCALARS) + len(GaugeReadings._fields) * len(self.sim.probes.names) + wall)
        return self.sim.particles.n * SNAPSHOT_BYTES_PER_PARTICLE + len(self.probe_rows) * row

    def _space_needed(self) -> int:
        return 2 * self._snapshot_bytes() + HDF5_METADATA_MARGIN

    def _require_space(self) -> None:
        """ENOSPC before a snapshot for which the file system lacks room: HDF5 running out of
        space in the middle of a sync can leave a file it cannot read back (seen on a full tmpfs:
        the probes' time variable became unreadable), so the run stops while the files are whole."""
        free, needed = free_bytes(self.run_dir), self._space_needed()
        if free is not None and free < needed:
            raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} ({free / 1024:.0f} KiB free, a snapshot "
                                        f"needs {needed / 1024:.0f} KiB with its margin)")

    def _write_snapshot(self, k: int, output_time: float) -> None:
        sim, part, ds = self.sim, self.sim.particles, self.particles
        ds["time"][k] = sim.time
        ds["step"][k] = sim.step_index
        ds["output_time"][k] = output_time
        names, velocities = axis_names(part.dim)
        for axis, name in enumerate(names):
            ds[name][k, :] = part.pos[:, axis].astype(np.float32)
        for axis, name in enumerate(velocities):
            ds[name][k, :] = part.vel[:, axis].astype(np.float32)
        ds["p"][k, :] = part.p.astype(np.float32)
        ds["n"][k, :] = sim.number_density.astype(np.float32)
        ds["free_surface"][k, :] = sim.free_surface.astype(np.int8)

    def probe(self, stats) -> None:
        self.probe_rows.append((stats.time, stats.step, stats.dt, stats.ppe_iterations, stats.ppe_residual,
                                stats.n_free_surface, int(self.sim.inactive.sum()), stats.kinetic_energy,
                                stats.potential_energy, stats.wall_work, self.sim.sample_probes(),
                                self.sim.sample_wall()))

    def _flush_probes(self) -> None:
        # Every row since the last complete snapshot is written, also when the probes' complete
        # count is already past it (a run killed between the two syncs of _mark_complete): the
        # resumed rows are bitwise the same, and a kill -9 inside probes.sync() can leave that
        # count on disk without the rows' data (seen: fill values kept as complete records).
        rows = self.probe_rows
        first = self.records
        last = first + len(rows)
        self.records, self.probe_rows = last, []
        if not rows:
            return
        pr = self.probes
        stats = pr[STATISTICS]
        for index, name in enumerate(ROW_SCALARS):
            targets = (pr, stats) if name == "time" else (pr,) if index < 2 else (stats,)
            for target in targets:
                # a resumed archive written before a statistic (or the statistics' time) existed
                # goes on without it
                if name in target.variables:
                    target[name][first:last] = np.array([row[index] for row in rows])
        if pr.dimensions["station"].size:
            readings = [row[len(ROW_SCALARS)] for row in rows]
            for name in GaugeReadings._fields:
                # a resumed archive written before the fluid count existed goes on without it
                if name in pr.variables:
                    pr[name][first:last, :] = np.array([getattr(reading, name) for reading in readings])
        # a resumed archive written before the wall profile existed goes on without it
        if WALL_LEVEL in pr.variables:
            series = stack([row[len(ROW_SCALARS) + 1] for row in rows], self.sim.wall_probe)
            for name in WallReadings._fields:
                pr[name][first:last] = getattr(series, name)

    def _mark_complete(self) -> None:
        # the pending attributes commit with the first new snapshot, so that a resume failing in
        # its middle leaves the history and t_end as they were
        for dataset in (self.particles, self.probes):
            dataset.setncatts(self.pending_attributes)
        self.pending_attributes = {}
        # probes first: a crash between the two leaves probe rows ahead of the snapshots, which
        # a resume recomputes identically, never snapshots without their rows
        self.probes.setncattr(COMPLETE_RECORDS, self.records)
        self.probes.sync()
        self.particles.setncattr(LAST_COMPLETE, self.snapshots)
        self.particles.setncattr(RECORDS_AT_LAST_SNAPSHOT, self.records)
        self.particles.sync()
        self.trusted_snapshots = self.snapshots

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
            if dataset is not None and dataset.isopen():
                dataset.close()


def free_bytes(run_dir: Path) -> int | None:
    """The room left to an unprivileged writer on run_dir's file system (None when unknown)."""
    try:
        stat = os.statvfs(run_dir)
    except OSError:
        return None
    return stat.f_bavail * stat.f_frsize


def write_error(run_dir: Path, error: RuntimeError, needed: int) -> OSError:
    """The OSError behind a failed netCDF write ("NetCDF: HDF error" says no more): ENOSPC when the
    file system has less room left than ``needed``, else EIO."""
    free = free_bytes(run_dir)
    if free is not None and free < needed:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return OSError(errno.EIO, f"{os.strerror(errno.EIO)} writing the netCDF files ({error})")


def newest_checkpoint(run_dir: Path, at_most_snapshots: int | None = None) -> tuple[dict, list[str]]:
    """The newest readable checkpoint of a run (a dict of arrays and counts) that the archive
    covers (no more than ``at_most_snapshots`` snapshots), and the ones skipped with why."""
    paths = sorted((Path(run_dir) / CHECKPOINTS).glob("state_*.npz"), reverse=True)
    skipped = []
    for path in paths:
        try:
            with np.load(path) as data:
                checkpoint = {key: data[key] for key in data.files}
        except Exception as error:  # a truncated zip fails in zipfile, zlib, numpy or pickle, all unusable
            skipped.append(f"{path.name}: unreadable ({type(error).__name__})")
            continue
        missing = [key for key in CHECKPOINT_COUNTS if key not in checkpoint]
        if missing:
            skipped.append(f"{path.name}: lacks {', '.join(missing)}")
        elif at_most_snapshots is not None and int(checkpoint["snapshots"]) > at_most_snapshots:
            skipped.append(f"{path.name}: ahead of the archive's {at_most_snapshots} complete snapshots")
        else:
            return checkpoint, skipped
    raise ArchiveError(f"{run_dir} holds no usable checkpoint to resume from"
                       + (f" ({'; '.join(skipped)})" if skipped else " (checkpoints/ is empty)"))


def read_run_json(run_dir: Path) -> dict:
    """run.json, or ArchiveError when it is missing or not valid JSON."""
    path = Path(run_dir) / RUN
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ArchiveError(f"{path} is unreadable ({error})") from error
    if not isinstance(record, dict):
        raise ArchiveError(f"{path} is not a JSON object")
    return record


def write_run_json(run_dir: Path, status: str, extra: dict | None = None) -> None:
    """Sets the status (and more fields) of run.json; a missing or corrupt one is started again."""
    try:
        record = read_run_json(run_dir)
    except ArchiveError as error:
        exists = (Path(run_dir) / RUN).exists()
        record = {"provenance": provenance(), **({"replaced": str(error)} if exists else {})}
    record["status"] = status
    record.update(extra or {})
    path, data = Path(run_dir) / RUN, (json.dumps(record, indent=2, sort_keys=True) + "\n").encode()
    try:
        _write_atomically(path, data)
    except OSError as error:
        # a full disk has no room for the copy, but still for the status in run.json's own blocks
        if error.errno not in (errno.ENOSPC, errno.EDQUOT) or not path.is_file():
            raise
        _write_in_place(path, data)


def holder() -> dict:
    """What run.json and run.lock record of the writing process."""
    return {"pid": os.getpid(), "host": socket.gethostname()}


def _open_locked(path: Path, flags: int, operation: int) -> int | None:
    """A descriptor of the file at ``path`` holding the flock ``operation``, or None when there is
    no such file (``flags`` without O_CREAT); OSError (BlockingIOError for a non-blocking lock
    held elsewhere) as os.open and fcntl.flock raise it. A lock file is removed by its holder
    while it holds it (RunLock.release), so a process that opened it before and won its lock
    after holds a file nobody else sees: it retries on the file that is at ``path`` now."""
    while True:
        try:
            fd = os.open(path, flags, 0o644)
        except FileNotFoundError:
            if flags & os.O_CREAT:
                raise
            return None
        try:
            fcntl.flock(fd, operation)
            opened = os.fstat(fd)
            current = os.stat(path)
        except FileNotFoundError:  # removed since it was opened
            os.close(fd)
            continue
        except BaseException:
            os.close(fd)
            raise
        if (opened.st_dev, opened.st_ino) == (current.st_dev, current.st_ino):
            return fd
        os.close(fd)


class RunLock:
    """One writer per run directory: an exclusive flock on run.lock, which names its holder, and
    snapshot.lock created for the readers; both are removed by :meth:`release`.

    The kernel drops a flock when its process dies, so a lock file still naming a process that
    holds no lock is stale and taken over (``stale`` says whose it was). A directory that cannot
    be written raises os.open's OSError, a run locked by a live writer RunBusyError."""

    #: a reader's liveness probe (writer_alive) holds the lock shared for microseconds; a writer
    #: retries for this long before it calls the run busy
    RETRY_SECONDS = 1.0

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)
        path = self.run_dir / LOCK
        deadline = wallclock.monotonic() + self.RETRY_SECONDS
        while True:
            try:
                self.fd = _open_locked(path, os.O_RDWR | os.O_CREAT, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if wallclock.monotonic() < deadline:
                    wallclock.sleep(0.05)
                    continue
                try:
                    owner = path.read_bytes()[:256].decode(errors="replace").strip()
                except OSError:  # released and removed just now
                    owner = ""
                raise RunBusyError(f"{run_dir} is being written by {owner or 'another process'}; wait for it to "
                                   "finish or stop it, then --resume") from None
        self.stale = os.pread(self.fd, 256, 0).decode(errors="replace").strip() or None
        os.ftruncate(self.fd, 0)
        me = holder()
        os.pwrite(self.fd, f"pid {me['pid']} on host {me['host']}\n".encode(), 0)
        try:
            (self.run_dir / SNAPSHOT_LOCK).touch()
        except OSError:
            self.release()
            raise

    def release(self) -> None:
        """Removes snapshot.lock (once no reader holds it) and run.lock, each while holding it, and
        unlocks. A directory removed meanwhile (a refused new run) has nothing left to remove; one
        that can no longer be written keeps the files, emptied as a killed writer's are not."""
        try:
            with contextlib.suppress(OSError):
                os.ftruncate(self.fd, 0)
                snapshot = _open_locked(self.run_dir / SNAPSHOT_LOCK, os.O_RDWR, fcntl.LOCK_EX)
                if snapshot is not None:
                    try:
                        os.unlink(self.run_dir / SNAPSHOT_LOCK)
                    finally:
                        os.close(snapshot)
                os.unlink(self.run_dir / LOCK)
        finally:
            os.close(self.fd)


class RunBusyError(ArchiveError):
    """Another process writes the run directory."""


def writer_alive(run_dir: Path) -> bool:
    """Whether a process holds the run's writer lock now."""
    try:
        fd = _open_locked(Path(run_dir) / LOCK, os.O_RDONLY, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    if fd is not None:
        os.close(fd)
    return False


@contextlib.contextmanager
def snapshot_lock(run_dir: Path, exclusive: bool):
    """Held exclusively while a snapshot is written and shared while mpsval reads, so that a
    reader of a live run never sees a snapshot half written (a run without the file, as a finished
    one is, or a read-only one is read without it)."""
    path = Path(run_dir) / SNAPSHOT_LOCK
    if exclusive:
        fd = _open_locked(path, os.O_RDWR | os.O_CREAT, fcntl.LOCK_EX)
    else:
        try:
            fd = _open_locked(path, os.O_RDONLY, fcntl.LOCK_SH)
        except OSError:
            fd = None
    try:
        yield
    finally:
        if fd is not None:
            os.close(fd)


class NotARunError(ArchiveError):
    """A path that is no run directory (bad input rather than a damaged run)."""


class RequestError(ArchiveError):
    """What a command asks of a readable run that it cannot give (a snapshot the run does not have,
    an output path that is not a directory): bad input, not a damaged run."""


def output_directory(out: Path) -> Path:
    """The output directory ``out`` of a command that writes outside a run (plot, export-vtk, vv),
    created if need be; RequestError naming --out when it is a file or cannot be written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RequestError(f"--out {out} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RequestError(f"cannot create --out {out}: {error.strerror or error}") from error
    try:
        tempfile.TemporaryFile(dir=out).close()
    except OSError as error:
        raise RequestError(f"--out {out} cannot be written ({error.strerror or error}); choose another --out") \
            from error
    return out


def require_run(run_dir: Path) -> Path:
    """The run directory, or NotARunError when it holds no run archive."""
    run_dir = Path(run_dir)
    if not (run_dir / PARTICLES).is_file():
        what = "does not exist" if not run_dir.exists() else f"holds no {PARTICLES}"
        raise NotARunError(f"{run_dir} is not a run directory: it {what}")
    return run_dir


def archive_counts(run_dir: Path) -> dict:
    """The trusted counts and the run attributes a resume needs, read from the archive."""
    with snapshot_lock(run_dir, exclusive=False):
        try:
            with netCDF4.Dataset(Path(run_dir) / PARTICLES) as ds, netCDF4.Dataset(Path(run_dir) / PROBES) as pr:
                attrs = ds.__dict__
                return {"snapshots": int(attrs[LAST_COMPLETE]), "records": int(pr.getncattr(COMPLETE_RECORDS)),
                        "t_end": float(attrs["mpsval_t_end"]), "case_sha256": attrs.get(CASE_SHA256),
                        "history": attrs.get("history", ""), "options": attrs["mpsval_options"]}
        except (OSError, KeyError, ValueError) as error:
            raise ArchiveError(f"the archive in {run_dir} is unreadable ({error})") from error


def _hash_group(digest, group, count: int) -> None:
    for name in sorted(group.ncattrs()):
        digest.update(f"attr {name}={group.getncattr(name)!r}\n".encode())
    for name in sorted(group.variables):
        variable = group.variables[name]
        variable.set_auto_maskandscale(False)
        values = variable[:count] if variable.dimensions[:1] == ("time",) else variable[:]
        digest.update(f"var {name} {variable.dtype} {variable.dimensions} {variable.__dict__!r}\n".encode())
        values = np.asarray(values)
        digest.update(repr(values.tolist()).encode() if values.dtype == object else values.tobytes())
    for name in sorted(group.groups):
        _hash_group(digest, group.groups[name], count)


def trusted_probe_records(particles: netCDF4.Dataset, probes: netCDF4.Dataset) -> int:
    """The probe records readers trust: the probes' complete count, but no more than it was when
    the last complete snapshot was marked (archives written before that attribute existed: the
    probes' count alone)."""
    records = int(probes.getncattr(COMPLETE_RECORDS))
    if RECORDS_AT_LAST_SNAPSHOT in particles.ncattrs():
        records = min(records, int(particles.getncattr(RECORDS_AT_LAST_SNAPSHOT)))
    return records


def trusted_digest(run_dir: Path) -> str:
    """sha256 of what readers trust in a run directory (see the module docstring)."""
    run_dir = Path(run_dir)
    digest = hashlib.sha256((run_dir / CASE).read_bytes())
    with snapshot_lock(run_dir, exclusive=False), netCDF4.Dataset(run_dir / PARTICLES) as particles, \
            netCDF4.Dataset(run_dir / PROBES) as probes:
        counts = {PARTICLES: int(particles.getncattr(LAST_COMPLETE)), PROBES: trusted_probe_records(particles, probes)}
        for name, ds in ((PARTICLES, particles), (PROBES, probes)):
            digest.update(name.encode())
            _hash_group(digest, ds, counts[name])
    return digest.hexdigest()


@contextlib.contextmanager
def open_particles(run_dir: Path):
    """particles.nc with only its completed snapshots, time in float seconds (also of a live run:
    the writer waits while this is open)."""
    with snapshot_lock(run_dir, exclusive=False), \
            xr.open_dataset(Path(run_dir) / PARTICLES, engine="netcdf4", decode_times=False) as ds:
        yield ds.isel(time=slice(0, int(ds.attrs[LAST_COMPLETE])))


@contextlib.contextmanager
def open_probes(run_dir: Path):
    """probes.nc with only its completed records, the per-step statistics merged in."""
    path = Path(run_dir) / PROBES
    with snapshot_lock(run_dir, exclusive=False):
        with netCDF4.Dataset(Path(run_dir) / PARTICLES) as particles, netCDF4.Dataset(path) as probes:
            records = trusted_probe_records(particles, probes)
        with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds, \
                xr.open_dataset(path, engine="netcdf4", decode_times=False, group=STATISTICS) as stats:
            # the statistics' time is the gauges' (an archive written before it existed has none)
            merged = xr.merge([ds, stats.drop_vars("time", errors="ignore")], combine_attrs="override").load()
    yield merged.isel(time=slice(0, records))


def dry_gauges(probes: xr.Dataset) -> np.ndarray:
    """Whether each gauge of ``probes`` (open_probes) was dry in every record: no fluid particle
    within its radius, so that its reading was never a water pressure. All False for an archive
    written before the fluid count, which cannot tell, and for one without records."""
    if FLUID_COUNT not in probes or not probes.sizes["time"]:
        return np.zeros(probes.sizes["station"], dtype=bool)
    return (probes[FLUID_COUNT].values == 0).all(axis=0)


def open_run(run_dir: Path) -> tuple[xr.Dataset, xr.Dataset]:
    """The complete snapshots and probe records of a run, loaded into memory, with time as float
    seconds (xarray alone decodes the CF time as dates in 1970): ``particles, probes = open_run(d)``."""
    with open_particles(run_dir) as particles, open_probes(run_dir) as probes:
        return particles.load(), probes
