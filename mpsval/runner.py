"""Running a case into a run directory: archive, checkpoints, restart, progress and failures.

Everything that can be refused (options, geometry, an existing archive) is refused before the
first file is written. A run that fails part-way stops with one line saying what happened, at
which step and time, and what to try; its archive keeps every completed snapshot.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import sys
import time as wallclock
from dataclasses import dataclass
from pathlib import Path

from mpsval.cases import Case
from mpsval.cases.schema import case_to_toml, check_geometry, load_case
from mpsval.io import run_archive as ra
from mpsval.kernels import compiled as fk
from mpsval.method.step import OutputSchedule, Simulation, SimulationError, resolve

LOGGER = logging.getLogger("mpsval")


class RunError(RuntimeError):
    """A run that stopped; the message is the one line shown to the user."""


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


def _progress_bar(t_end: float, start: float):
    from tqdm import tqdm

    return tqdm(total=t_end, initial=start, unit="s", disable=not sys.stderr.isatty(), dynamic_ncols=True,
                bar_format="{l_bar}{bar}| t = {n:.4f}/{total:.4g} s [{elapsed}<{remaining}{postfix}]")


def prepare(case: Case, out_dir: Path, method=None, dx=None, t_end=None, options=None) -> Case:
    """The resolved case of a new run (refusing bad input before anything is written)."""
    opts, dx, t_end = resolve(case, method, dx, t_end, options)
    check_geometry(case, dx)
    if (out_dir / ra.PARTICLES).exists() or (out_dir / ra.CASE).exists():
        raise RunError(f"{out_dir} already holds a run; use --resume to continue it or choose another --out")
    if out_dir.exists() and not out_dir.is_dir():
        raise RunError(f"--out {out_dir} exists and is not a directory")
    preset = opts.preset_name() or (method if isinstance(method, str) else case.method)
    return dataclasses.replace(case, dx=dx, t_end=t_end, method=preset, options=opts.to_dict())


def run(case: Case, out_dir: Path, *, resume: bool = False, checkpoint_every: int = 10, on_leave: str | None = None,
        threads: int | None = None, argv: list[str] | None = None) -> RunOutcome:
    """Runs a resolved case (see prepare) into out_dir, or resumes the run there; ``on_leave``
    overrides the case's choice."""
    out_dir = Path(out_dir)
    if threads is not None:
        fk.set_threads(threads)
    if resume:
        if not (out_dir / ra.CASE).is_file():
            raise RunError(f"{out_dir} holds no run to resume (no {ra.CASE}); start it without --resume")
        case = load_case(out_dir / ra.CASE)
        checkpoint = ra.newest_checkpoint(out_dir)
    else:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
            (out_dir / ra.CASE).write_text(case_to_toml(case))
        except OSError as error:
            raise RunError(f"cannot create the run directory {out_dir}: {error.strerror or error}; "
                           "choose another --out") from error
        checkpoint = None
    handler = _log_to(out_dir)
    on_leave = on_leave or case.on_leave
    opts, _, _ = resolve(case, None, None, None, None)
    sim = Simulation(case, opts, case.dx, on_leave=on_leave)
    attributes = {"mpsval_case": case.name, "mpsval_method": case.method, "mpsval_dx": case.dx,
                  "mpsval_t_end": case.t_end, "mpsval_options": opts.to_dict(), "mpsval_on_leave": on_leave}
    writer = None
    started = wallclock.perf_counter()
    try:
        if checkpoint is not None:
            sim.restore(checkpoint)
            schedule = OutputSchedule(case.output_interval, float(checkpoint["next_output"]))
            writer = ra.RunWriter(out_dir, sim, attributes, resume=checkpoint)
            LOGGER.info("resumed at step %d, t = %.6g s from its checkpoint", sim.step_index, sim.time)
            ra.write_run_json(out_dir, "running", {"resumed_at_step": sim.step_index})
        else:
            schedule = OutputSchedule(case.output_interval)
            ra.write_run_json(out_dir, "running", {"argv": argv or sys.argv})
            writer = ra.RunWriter(out_dir, sim, attributes)
            writer.snapshot()
            writer.checkpoint(schedule.next_time)
            LOGGER.info("started %s with %s, dx = %g m, %d particles (%d fluid)", case.name, case.method, case.dx,
                        sim.particles.n, sim.n_fluid)
        _loop(sim, writer, schedule, case.t_end, checkpoint_every)
        ra.write_run_json(out_dir, "complete", {"steps": sim.step_index, "time": sim.time})
        LOGGER.info("finished at step %d, t = %.6g s", sim.step_index, sim.time)
    except SimulationError as error:
        message = f"run stopped: {error}"
        LOGGER.error(message)
        _record_failure(out_dir, message)
        raise RunError(f"{message}. The archive in {out_dir} keeps {writer.snapshots if writer else 0} complete "
                       "snapshot(s).") from error
    except OSError as error:
        message = (f"cannot write the run archive in {out_dir} at step {sim.step_index}, t = {sim.time:.6g} s: "
                   f"{error.strerror or error}; free disk space or choose another --out, then --resume")
        LOGGER.error(message)
        _record_failure(out_dir, message)
        raise RunError(message) from error
    finally:
        if writer is not None:
            writer.close()
        LOGGER.removeHandler(handler)
        handler.close()
    return RunOutcome(out_dir, sim.step_index, sim.time, writer.snapshots, wallclock.perf_counter() - started)


def _record_failure(out_dir: Path, message: str) -> None:
    with contextlib.suppress(OSError):
        ra.write_run_json(out_dir, "failed", {"error": message})


def _loop(sim: Simulation, writer: ra.RunWriter, schedule: OutputSchedule, t_end: float, checkpoint_every: int) -> None:
    bar = _progress_bar(t_end, sim.time)
    previous = [sim.time]

    def record(sim: Simulation, stats, snapshot_due: bool) -> None:
        writer.probe(stats)
        if snapshot_due:
            writer.snapshot()
            if writer.snapshots % checkpoint_every == 0 or sim.finished(t_end):
                writer.checkpoint(schedule.next_time)
        bar.set_postfix_str(f"dt={stats.dt:.2e} s, {sim.particles.n} particles, PPE {stats.ppe_iterations} it",
                            refresh=False)
        bar.update(sim.time - previous[0])
        previous[0] = sim.time

    try:
        sim.advance(t_end, schedule, [record])
    finally:
        bar.close()
