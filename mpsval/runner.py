"""Running a case into a run directory: archive, checkpoints, restart, progress and failures.

Everything that can be refused (options, geometry, memory, a step count beyond reach, an existing
archive, a run another process writes) is refused before the first file is written. A run that
fails part-way stops with one line saying what happened, at which step and time, and what to try;
its archive keeps every completed snapshot. A resume continues the run exactly as it was created
(its case.toml must be unchanged) and changes nothing readers trust until its first new snapshot.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import hashlib
import json
import logging
import shutil
import signal
import sys
import threading
import time as wallclock
from dataclasses import dataclass
from pathlib import Path

from mpsval.cases import Case
from mpsval.cases.schema import case_to_toml, check_geometry, load_case
from mpsval.io import run_archive as ra
from mpsval.io.progress import QUIET, Progress
from mpsval.kernels import compiled as fk
from mpsval.method.options import MethodOptions, resolve
from mpsval.method.schedule import OutputSchedule
from mpsval.method.step import Simulation, SimulationError

LOGGER = logging.getLogger("mpsval")

#: peak resident bytes per particle of a run, by its dimension: benchmarks/solver.py's worker
#: (ru_maxrss minus the resident size before the case is built, over N), run as
#: `python benchmarks/solver.py --worker amg 1 3 DX 2` on the Lobovsky dam break, measured 4304
#: at dx = 2 mm (50.7 k particles) and 4494 at dx = 1 mm (191 k particles); in 3-D the same
#: measure on hydrostatic-3d with cmps-hs (2 steps, then 3), 8332 at dx = 10 mm (18.2 k particles)
#: and 9880 at dx = 6.67 mm (42.4 k): about 3.5 times the neighbours of 2-D. Rounded up for the
#: archive buffers and the probe rows, and in 3-D for its growth with N
BYTES_PER_PARTICLE = {2: 5000, 3: 11000}
#: a run refuses to start (or stops) when its projected step count to t_end exceeds this: at the
#: cost of the smallest runs (about 1 ms per step, the 200-particle tank of the tests) 10^7 steps
#: take hours, and a dt that small is a setting error (nu, dx) rather than a wish
MAX_STEPS = 10_000_000
#: ... or when dt falls below this fraction of the output interval (over 10^6 steps per snapshot)
DT_FLOOR_PER_OUTPUT_INTERVAL = 1e-6
#: what to try, for the criterion that limits dt (Simulation.time_step_limits)
DT_REMEDIES = {"courant": "a larger dx, or look for particles accelerating without bound (a blow-up)",
               "viscous": "a smaller nu or a larger dx (the viscous limit is viscous_number dx^2 / nu)",
               "dt_max": "a larger dt_max_number (or dt_max in seconds with dt_max_number = 0)",
               "acceleration": "a smaller dx, or look for particles accelerating without bound (a blow-up)",
               "wall_acceleration": "a gentler wall motion or a larger dx (the limit is wall_acceleration_number "
                                    "sqrt(dx / the wall's peak acceleration))",
               "growth": "time_step_speed = free-fall (the growth limit only follows a dt that fell)"}
SIGNAL_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}
#: the progress bar of a run on a terminal: simulated time against t_end
BAR_FORMAT = "{l_bar}{bar}| t = {n:.4f}/{total:.4g} s [{elapsed}<{remaining}{postfix}]"


class RunError(RuntimeError):
    """A run that stopped; the message is the one line shown to the user (exit 1)."""

    exit_code = 1


class RunInputError(RunError):
    """A run refused for its input (case, options, paths, a run busy elsewhere): exit 2."""

    exit_code = 2


class Interrupted(RunError):
    """SIGINT or SIGTERM: the run stopped with status "interrupted" (exit 128 + signal)."""

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.exit_code = 128 + signum


class _Signal(BaseException):
    """Raised by the handler; a BaseException so that no `except Exception` swallows it."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


@dataclass
class RunOutcome:
    run_dir: Path
    steps: int
    time: float
    snapshots: int
    seconds: float


def _log_to(run_dir: Path) -> logging.Handler:
    handler = logging.FileHandler(run_dir / ra.LOG)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    LOGGER.addHandler(handler)
    LOGGER.setLevel(logging.INFO)
    return handler


def prepare(case: Case, out_dir: Path, method=None, dx=None, t_end=None, options=None) -> Case:
    """The case of a new run as the user wrote it, with the call's method, dx, t_end and options over
    the case's own, once it resolves (bad input is refused before anything is written). The run
    resolves it once more into the options it records (``mpsval_options``), which a resume reads back.
    MethodOptions given as ``method`` are kept whole, as the case's options."""
    opts, dx, t_end = resolve(case, method, dx, t_end, options)
    check_geometry(case, dx)
    _refuse_existing(out_dir)
    if isinstance(method, MethodOptions):
        return dataclasses.replace(case, dx=dx, t_end=t_end, method=opts.preset_name() or case.method,
                                   options=opts.to_dict())
    return dataclasses.replace(case, dx=dx, t_end=t_end, method=case.method if method is None else method,
                               options={**case.options, **(options or {})})


def _refuse_existing(out_dir: Path) -> None:
    if (out_dir / ra.PARTICLES).exists() and not (out_dir / ra.CASE).exists():
        raise RunInputError(f"{out_dir} holds a run whose {ra.CASE} is missing; choose another --out (or put the "
                            f"case file back as {out_dir / ra.CASE} to resume it)")
    if (out_dir / ra.PARTICLES).exists() or (out_dir / ra.CASE).exists():
        raise RunInputError(f"{out_dir} already holds a run; use --resume to continue it or choose another --out")
    if out_dir.exists() and not out_dir.is_dir():
        raise RunInputError(f"--out {out_dir} exists and is not a directory")
    # a run writes particles.nc, probes.nc and more: a user's own files of those names would be lost
    foreign = sorted(p.name for p in out_dir.iterdir() if p.name not in (ra.LOCK, ra.SNAPSHOT_LOCK)) \
        if out_dir.is_dir() else []
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise RunInputError(f"--out {out_dir} holds files that are not a run ({shown}); choose a new or empty "
                            "directory")


def case_sha256(text: bytes) -> str:
    return hashlib.sha256(text).hexdigest()


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (None where there is none)."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _check_memory(sim: Simulation) -> None:
    per_particle = BYTES_PER_PARTICLE[sim.dim]
    needed = sim.particles.n * per_particle
    available = available_memory()
    if available is not None and needed > available:
        raise RunInputError(f"{sim.particles.n} particles at dx = {sim.dx:g} m need about {needed / 1e9:.2g} GB "
                            f"({per_particle} bytes per particle of a {sim.dim}-D run, measured) but "
                            f"{available / 1e9:.2g} GB are "
                            "available; use a larger --dx, or --ignore-memory-check to run anyway")


def _check_pace(sim: Simulation, dt: float, t_end: float, max_steps: int) -> None:
    """Stops a run whose dt has collapsed: below the floor, or too many steps to t_end."""
    projected = sim.step_index + (t_end - sim.time) / dt
    floor = DT_FLOOR_PER_OUTPUT_INTERVAL * sim.case.output_interval
    if projected <= max_steps and dt >= floor:
        return
    limits = sim.time_step_limits()
    criterion = min(limits, key=limits.get)
    reason = (f"about {projected:.2g} steps to t_end = {t_end:g} s, over the bound of {max_steps:g} (--max-steps)"
              if projected > max_steps else f"below the floor of {floor:.2g} s ({DT_FLOOR_PER_OUTPUT_INTERVAL:g} "
              "output intervals)")
    raise SimulationError(f"dt = {dt:.3g} s, limited by the {criterion} criterion, gives {reason}; "
                          f"try {DT_REMEDIES[criterion]}", sim.step_index, sim.time)


@contextlib.contextmanager
def _signals_stop_the_run():
    """SIGINT and SIGTERM raise _Signal in the time loop (the main thread only can handle them)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise _Signal(signum)

    previous = {number: signal.signal(number, handler) for number in SIGNAL_NAMES}
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


@dataclass
class _Resume:
    """What a resume takes from the run directory."""

    case: Case
    checkpoint: dict
    trusted: tuple[int, int]
    t_end: float
    history: str
    #: checkpoints passed over, with why (logged once the run's log is open)
    skipped: list[str]
    #: the options the run was created with, as its archive records them
    options: MethodOptions


def _resumable(out_dir: Path, extend_t_end: float | None) -> _Resume:
    """The case, checkpoint and trusted counts of a run to resume, or RunError saying why not."""
    try:
        text = (out_dir / ra.CASE).read_bytes()
    except OSError as error:
        raise RunInputError(f"{out_dir} holds no run to resume ({ra.CASE}: {error.strerror or error}); "
                            "start it without --resume") from error
    try:
        archive = ra.archive_counts(out_dir)
    except ra.ArchiveError as error:
        raise RunError(f"cannot resume: {error}; start a new run with mpsval run {out_dir / ra.CASE} "
                       "--out NEW_DIR") from error
    if archive["case_sha256"] is not None and archive["case_sha256"] != case_sha256(text):
        raise RunInputError(f"{out_dir / ra.CASE} changed since the run was created (sha256 "
                            f"{case_sha256(text)[:12]}, created with {archive['case_sha256'][:12]}); a run keeps its "
                            f"case: restore the file, or start a new run from it with mpsval run {out_dir / ra.CASE} "
                            "--out NEW_DIR")
    case = load_case(out_dir / ra.CASE)
    try:
        checkpoint, skipped = ra.newest_checkpoint(out_dir, archive["snapshots"])
    except ra.ArchiveError as error:
        raise RunError(f"cannot resume: {error}") from error
    try:
        options = MethodOptions(**json.loads(archive["options"]))
    except (TypeError, ValueError) as error:
        raise RunError(f"cannot resume: the archive's recorded options are not this version's ({error}); start a new "
                       f"run with mpsval run {out_dir / ra.CASE} --out NEW_DIR") from error
    t_end = archive["t_end"]
    if extend_t_end is not None and extend_t_end <= t_end:
        raise RunInputError(f"--extend-t-end {extend_t_end:g} must be later than the run's t_end = {t_end:g} s")
    return _Resume(case, checkpoint, (archive["snapshots"], archive["records"]), extend_t_end or t_end,
                   archive["history"], skipped, options)


def run(case: Case | None, out_dir: Path, *, resume: bool = False, extend_t_end: float | None = None,
        checkpoint_every: int = 10, on_leave: str | None = None, threads: int | None = None,
        argv: list[str] | None = None, max_steps: int = MAX_STEPS, check_memory: bool = True,
        progress: Progress = QUIET) -> RunOutcome:
    """Runs a resolved case (see prepare) into out_dir, or resumes the run there (to its t_end,
    or to ``extend_t_end``); ``on_leave`` overrides the case's choice, ``progress`` says where
    the progress goes (default: nowhere; the log has it). The run's lock files are removed when
    it ends, also when it fails or is stopped by a signal; a killed run leaves them, and the next
    writer takes the lock over."""
    out_dir = Path(out_dir)
    if checkpoint_every < 1:
        raise RunInputError(f"checkpoint_every = {checkpoint_every} must be at least 1")
    if threads is not None:
        fk.set_threads(threads)
    if resume and not (out_dir / ra.CASE).is_file():
        if (out_dir / ra.PARTICLES).exists():
            raise RunInputError(f"{out_dir} holds a run whose {ra.CASE} is missing, so it cannot be resumed (the "
                                f"archive keeps only its SHA-256): put the case file back as {out_dir / ra.CASE}, "
                                "or start a new run with another --out")
        raise RunInputError(f"{out_dir} holds no run to resume (no {ra.CASE}); start it without --resume")
    created = not resume and not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise RunError(f"cannot create the run directory {out_dir}: {error.strerror or error}; "
                       "choose another --out") from error
    try:
        lock = ra.RunLock(out_dir)
    except ra.RunBusyError as error:
        raise RunInputError(str(error)) from error
    except OSError as error:
        advice = ("resume a copy of it in a writable place (mpsval run --resume --out COPY)" if resume
                  else "choose another --out")
        raise RunInputError(f"--out {out_dir} cannot be written ({error.strerror or error}); {advice}") from error
    try:
        return _run_locked(case, out_dir, resume, extend_t_end, checkpoint_every, on_leave, argv, max_steps,
                           check_memory, lock, created, progress)
    finally:
        lock.release()


def _run_locked(case, out_dir, resume, extend_t_end, checkpoint_every, on_leave, argv, max_steps, check_memory,
                lock, created, progress) -> RunOutcome:
    if resume:
        resumed = _resumable(out_dir, extend_t_end)
        case, t_end, opts = resumed.case, resumed.t_end, resumed.options
    else:
        _refuse_existing(out_dir)  # again: another process may have started it since prepare()
        t_end = case.t_end
        opts, _, _ = resolve(case, None, None, None, None)
    on_leave = on_leave or case.on_leave
    try:
        sim = Simulation(case, opts, case.dx, on_leave=on_leave)
        if check_memory:
            _check_memory(sim)
        if resume:
            sim.restore(resumed.checkpoint)
        _check_pace(sim, sim.time_step(), t_end, max_steps)
    except (RunError, SimulationError, ValueError) as error:
        if created:  # refused before anything but the lock was written: leave no trace
            shutil.rmtree(out_dir, ignore_errors=True)
        if isinstance(error, ValueError):
            raise RunInputError(str(error)) from error
        if isinstance(error, SimulationError):
            raise RunError(f"refused to start: {error}") from error
        raise
    if not resume:
        text = case_to_toml(case)
        (out_dir / ra.CASE).write_text(text)
        sha = case_sha256(text.encode())
    else:
        sha = case_sha256((out_dir / ra.CASE).read_bytes())
    handler = _log_to(out_dir)
    for reason in resumed.skipped if resume else ():
        LOGGER.warning("skipped checkpoint %s", reason)
    if lock.stale:
        LOGGER.warning("took over the stale lock of %s (that process is gone)", lock.stale)
    attributes = {"mpsval_case": case.name, "mpsval_method": case.method, "mpsval_dx": case.dx,
                  "mpsval_t_end": t_end, "mpsval_options": opts.to_dict(), "mpsval_on_leave": on_leave,
                  ra.CASE_SHA256: sha}
    writer = None
    started = wallclock.perf_counter()
    status = {**ra.holder(), "heartbeat": _now()}
    try:
        with _signals_stop_the_run():
            if resume:
                checkpoint = resumed.checkpoint
                schedule = OutputSchedule(case.output_interval, float(checkpoint["next_output"]))
                # every resume is recorded, an extension with its new t_end
                event = f"resumed at step {sim.step_index}, t = {sim.time:.6g} s"
                pending = {}
                if extend_t_end is not None:
                    pending["mpsval_t_end"] = t_end
                    event += f", t_end extended from {case.t_end:g} s to {t_end:g} s"
                pending["history"] = f"{resumed.history}\n{_now()}: {event} by {' '.join(argv or sys.argv)}"
                if sim.finished(t_end):
                    raise RunInputError(f"{out_dir} is complete at t_end = {t_end:g} s; to run it longer: mpsval run "
                                        f"--resume --out {out_dir} --extend-t-end T")
                writer = ra.RunWriter(out_dir, sim, attributes, resume=checkpoint, trusted=resumed.trusted,
                                      pending_attributes=pending)
                LOGGER.info("resumed at step %d, t = %.6g s from its checkpoint (the archive holds %d complete "
                            "snapshots)", sim.step_index, sim.time, resumed.trusted[0])
                ra.write_run_json(out_dir, "running", {**status, "resumed_at_step": sim.step_index, "t_end": t_end})
            else:
                schedule = OutputSchedule(case.output_interval)
                ra.write_run_json(out_dir, "running", {**status, "argv": argv or sys.argv, "case_sha256": sha,
                                                       "t_end": t_end})
                writer = ra.RunWriter(out_dir, sim, attributes)
                sim.update_diagnostics()
                writer.snapshot(0.0)
                writer.checkpoint(schedule.next_time)
                LOGGER.info("started %s with %s, dx = %g m, %d particles (%d fluid)", case.name, case.method,
                            case.dx, sim.particles.n, sim.n_fluid)
            _loop(sim, writer, schedule, t_end, checkpoint_every, max_steps, out_dir, progress)
        ra.write_run_json(out_dir, "complete", {"steps": sim.step_index, "time": sim.time, "heartbeat": _now()})
        LOGGER.info("finished at step %d, t = %.6g s", sim.step_index, sim.time)
    except RunInputError:
        raise
    except _Signal as stop:
        name = SIGNAL_NAMES[stop.signum]
        message = (f"interrupted by {name} at step {sim.step_index}, t = {sim.time:.6g} s; the archive keeps "
                   f"{writer.trusted_snapshots if writer else 0} complete snapshot(s); continue with mpsval run "
                   f"--resume --out {out_dir}")
        LOGGER.error(message)
        _record(out_dir, "interrupted", message)
        raise Interrupted(message, stop.signum) from None
    except (SimulationError, MemoryError) as error:
        reason = str(error) if isinstance(error, SimulationError) else (
            f"out of memory at step {sim.step_index}, t = {sim.time:.6g} s; use a larger --dx")
        message = f"run stopped: {reason}"
        LOGGER.error(message)
        _record(out_dir, "failed", message)
        raise RunError(f"{message}. The archive in {out_dir} keeps {writer.trusted_snapshots if writer else 0} "
                       "complete snapshot(s).") from error
    except OSError as error:
        message = (f"cannot write the run archive in {out_dir} at step {sim.step_index}, t = {sim.time:.6g} s: "
                   f"{error.strerror or error}; free disk space or choose another --out, then --resume")
        LOGGER.error(message)
        _record(out_dir, "failed", message)
        raise RunError(message) from error
    finally:
        if writer is not None:
            with contextlib.suppress(OSError, RuntimeError):
                writer.close()
        LOGGER.removeHandler(handler)
        handler.close()
    return RunOutcome(out_dir, sim.step_index, sim.time, writer.snapshots, wallclock.perf_counter() - started)


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).replace(microsecond=0).isoformat()


def _record(out_dir: Path, status: str, message: str) -> None:
    """The final status; a disk too full for run.json too leaves the archive as the record."""
    with contextlib.suppress(OSError):
        ra.write_run_json(out_dir, status, {"error": message, "heartbeat": _now()})


def _loop(sim: Simulation, writer: ra.RunWriter, schedule: OutputSchedule, t_end: float, checkpoint_every: int,
          max_steps: int, out_dir: Path, progress: Progress) -> None:
    meter = progress.meter("mpsval run", t_end, sim.time, bar_format=BAR_FORMAT)
    wall_start = wallclock.perf_counter()

    def record(sim: Simulation, stats, snapshot_due: bool) -> None:
        writer.probe(stats)
        if snapshot_due:
            due_step, due_time = schedule.last_due or (None, None)
            writer.snapshot(due_time if due_step == sim.step_index else t_end)
            if writer.snapshots % checkpoint_every == 0 or sim.finished(t_end):
                writer.checkpoint(schedule.next_time)
            ra.write_run_json(out_dir, "running", {"heartbeat": _now(), "step": sim.step_index, "time": sim.time})
            LOGGER.info("snapshot %d at step %d, t = %.6g / %.6g s, dt = %.3g s, %.0f s wall", writer.snapshots - 1,
                        sim.step_index, sim.time, t_end, stats.dt, wallclock.perf_counter() - wall_start)
        _check_pace(sim, stats.dt, t_end, max_steps)
        meter.update(sim.time, f"dt={stats.dt:.2e} s, {sim.particles.n} particles, PPE {stats.ppe_iterations} it",
                     f"step {sim.step_index}, t = {sim.time:.6g} / {t_end:.6g} s, dt = {stats.dt:.3g} s")

    try:
        sim.advance(t_end, schedule, [record])
    finally:
        meter.close()
