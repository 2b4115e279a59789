"""The V&V campaign of `mpsval vv`: profiles, the run, and the files it leaves behind.

One run computes the consistency ratios, the convergence study and the momentum invariants, runs
the validation cases (:mod:`mpsval.vv.validation`) for every preset at the profile's
resolutions, writes them as the groups of one V&V archive (``vv.nc``) and builds the report (HTML,
markdown and plots) from that archive alone (:mod:`mpsval.vv.report`), so `mpsval report` can
rebuild it later.

The validation runs are independent tasks (:mod:`mpsval.vv.tasks`) on Dask: a LocalCluster of
worker processes, or an existing scheduler (``--scheduler``; the campaign directory must then be
on a file system the workers share). Each task writes its own archive under ``runs/`` and a task
whose archive is there with the same key is reused, so an interrupted campaign resumes and a
finished one reruns nothing. A failed task is reported with its one-line error; the campaign goes
on. Workers x OpenMP threads per task <= cores, with passive waiting (the spinning default made
two threads slower than one on a busy machine). An output directory that cannot be written and a
scheduler that cannot be reached are refused (CampaignInputError) before anything starts.
:func:`strict_failures` lists, from the archive, the gated checks that fail for an operator or a
case that a preset uses (``mpsval vv --strict``).
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import dask
import numpy as np
import xarray as xr
from distributed import Client, LocalCluster, as_completed

from mpsval.cases.builtin import builtin_case
from mpsval.io import run_archive
from mpsval.io import vv_archive as archive
from mpsval.io.progress import QUIET, Meter, Progress
from mpsval.method.options import PRESETS, MethodOptions
from mpsval.vv import convergence as cv
from mpsval.vv import report
from mpsval.vv import validation as val
from mpsval.vv.conservation import conservation
from mpsval.vv.tasks import Task, TaskOutcome
from mpsval.vv.validation import CaseRuns

ARCHIVE_NAME = "vv.nc"


class CampaignInputError(ValueError):
    """A campaign refused before anything starts, for its input (the command line's exit 2)."""


@dataclass(frozen=True)
class Profile:
    """Sizes of one campaign: particles per side of the verification box for each level and
    dimension, and random-cloud sizes of the conservation check."""

    name: str
    per_side: dict[int, tuple[int, ...]]
    cloud_particles: dict[int, int]
    re_over_l0: tuple[float, ...] = cv.RE_OVER_L0
    #: validation cases: resolutions (dx, m) and end time of each
    validation: dict[str, CaseRuns] | None = None
    presets: tuple[str, ...] = tuple(PRESETS)
    #: the profile whose gates the validation rows follow ("" = this one): a campaign of some of the
    #: full profile's runs gates them as the full profile does
    gates_of: str = ""


#: surge-front column width L (mpsval/cases/surge-front)
_L = 0.146
#: standing-wave still-water depth h (mpsval/cases/standing-wave; its linear period is T = 1.182 s)
_H = 0.5
#: quick: every case coarse, the Hu-Kashiwagi, Lobovsky and hydrostatic cases at three resolutions in
#: ratio 1.5 for the Grid Convergence Index (mpsval.vv.gci), the standing wave at h/20 over one period;
#: full: the same three cases and the standing wave (h/20, h/30, h/45 over four periods: whole
#: particles across the tank and the depth at each) at three resolutions down to the paper's
#: (Hu & Kashiwagi dx = 4 mm) and to the Lobovsky runs of benchmarks/pressure.py (dx = 5 mm), the
#: surge front at two. The 3-D still box hydrostatic-3d: at H/10 to 0.3 s in quick, at H/10, H/15 and
#: H/22.7 to 1 s in full (their cost in its README); and, in the full profile only, the 3-D Kleefsman dam
#: break at one resolution for two presets (KLEEFSMAN_RUNS).
QUICK_VALIDATION = {
    "dam-break-hu-kashiwagi": CaseRuns((0.015, 0.01, 0.0066), 0.9),
    "dam-break-lobovsky": CaseRuns((0.03, 0.02, 0.0133), 1.2),
    "surge-front": CaseRuns((_L / 10,), 0.4),
    "hydrostatic": CaseRuns((0.015, 0.01, 0.0066), 1.0),
    "flip-through-hattori": CaseRuns((0.01,), 1.5),
    "standing-wave": CaseRuns((_H / 20,), 1.19),
    "hydrostatic-3d": CaseRuns((0.02,), 0.3),
}
#: SPHERIC Test 2 (mpsval/cases/dam-break-kleefsman) to t = 2 s at the finest dx whose run is predicted to take about
#: an hour on one core, so that its two runs share two cores for an hour; the best preset and cmps-hs only (every
#: preset would take five hours), and no three-grid study (runs at dx / 1.5 and dx / 2.25 would take about 5 and 60
#: times as long); the case README gives the measured cost and the prediction
KLEEFSMAN_RUNS = CaseRuns((0.0275,), 2.0, presets=("cmps-hs", "cmps-hs-hl-wc-asym-vp-shift"))
FULL_VALIDATION = {
    "dam-break-hu-kashiwagi": CaseRuns((0.009, 0.006, 0.004), 0.9),
    "dam-break-lobovsky": CaseRuns((0.01125, 0.0075, 0.005), 1.2),
    "surge-front": CaseRuns((_L / 20, _L / 40), 0.4),
    "hydrostatic": CaseRuns((0.01, 0.0066, 0.0044), 2.0),
    "flip-through-hattori": CaseRuns((0.0075, 0.005), 1.5),
    "standing-wave": CaseRuns((_H / 20, _H / 30, _H / 45), 4.73),
    "hydrostatic-3d": CaseRuns((0.02, 0.0133, 0.0088), 1.0),
    "dam-break-kleefsman": KLEEFSMAN_RUNS,
}

#: per_side values are 2^a 3^b (b <= 1), so that the lattice spacing 3/N is a binary fraction
#: (mpsval.vv.distributions); the verification of quick takes about a minute on 2 cores, full a few
PROFILES = {
    "quick": Profile("quick", {2: (24, 48, 96, 192), 3: (16, 24, 32, 48)}, {2: 4000, 3: 8000},
                     validation=QUICK_VALIDATION),
    "full": Profile("full", {2: (24, 48, 96, 192, 384), 3: (16, 24, 32, 48, 64)}, {2: 40000, 3: 60000},
                    validation=FULL_VALIDATION),
}


def presets_using(option: str) -> list[str]:
    """The presets that use an operator, from its ``option`` text ("concern = value[, value]
    (remark)"; "(number density: every method)")."""
    if option.startswith("(") and "every method" in option:
        return list(PRESETS)
    concern, _, values = option.partition("=")
    allowed = {v.strip() for v in values.split("(")[0].split(",")}
    return [name for name, fixed in PRESETS.items() if getattr(MethodOptions(**fixed), concern.strip()) in allowed]


def strict_failures(tree: xr.DataTree) -> list[str]:
    """From the archive alone: the gated order checks that miss for an operator some preset uses,
    and the gated validation rows that are not met (missed or no reference series)."""
    lines = []
    conv = tree["convergence"].to_dataset()
    if "used_by_presets" in conv:
        for index in zip(*np.nonzero(conv.order_check.values == cv.MISS), strict=True):
            case = conv.order_check[index]
            op = case.operator.item()
            users = str(conv.used_by_presets.sel(operator=op).item())
            if users:
                lines.append(f"convergence: {op} ({users}), {int(case.space_dim.item())}-D, "
                             f"{case.distribution.item()}, re/l0 = {case.re_over_l0.item():g}: order check missed")
    if "validation" in tree:
        lines += val.strict_failures({name: node.to_dataset() for name, node in tree["validation"].children.items()})
    return lines


@dataclass(frozen=True)
class Workers:
    """Where the campaign's tasks run: ``scheduler`` an address ("tcp://host:8786") or None for a
    LocalCluster of ``processes`` worker processes (None: one per core); ``threads`` OpenMP threads
    per task (None: cores // workers, at least 1)."""

    scheduler: str | None = None
    processes: int | None = None
    threads: int | None = None

    def local_sizes(self) -> tuple[int, int]:
        cores = os.cpu_count() or 1
        processes = self.processes or cores
        return processes, self.threads or max(1, cores // processes)


def _cost(task: Task) -> float:
    """Relative cost, to start the longest runs first: particles x steps per unit of fluid volume,
    ~ dx^-dim x t_end / dx."""
    return task.t_end / task.dx ** (builtin_case(task.case).dim + 1)


def _one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"failed: {type(error).__name__}: {text[0] if text else ''}"


def _collect(futures: dict, client: Client, meter: Meter, outcomes: dict[Task, TaskOutcome]) -> None:
    """Fills ``outcomes`` as the futures finish, with the progress up to date: per finished run
    the counts, and a line naming the run, k of n and its wall time. The time left is estimated
    from the finished runs' share of the cost of the runs not reused (a reused run takes none)."""
    failed = reused = 0
    total_cost = sum(map(_cost, futures.values()))
    done_cost = reused_cost = 0.0
    for future in as_completed(futures):
        task = futures[future]
        try:
            outcome = future.result()
        except Exception as error:  # any error of one run is that run's result, not the campaign's
            outcome = TaskOutcome(task, _one_line(error), math.nan, False)
        outcomes[task] = outcome
        failed += outcome.status.startswith("failed")
        reused += outcome.reused
        if outcome.reused:
            reused_cost += _cost(task)
        else:
            done_cost += _cost(task)
        running = sum(len(keys) for keys in client.processing().values())
        to_run = total_cost - reused_cost
        meter.update(len(outcomes), f"done {len(outcomes)}, running {running}, failed {failed}, reused {reused}",
                     f"[{len(outcomes)}/{len(futures)}] {task.case} {task.preset} dx = {task.dx:g} m: {outcome.status}"
                     + (" (reused)" if outcome.reused else f" in {outcome.wall_seconds:.1f} s"),
                     fraction=done_cost / to_run if to_run > 0 else 1.0)


def _connect(workers: Workers, processes: int) -> tuple[LocalCluster | None, Client]:
    """The client of the campaign's scheduler, and the LocalCluster when it is ours."""
    if not workers.scheduler:
        cluster = LocalCluster(n_workers=processes, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        return cluster, Client(cluster)
    try:
        return None, Client(workers.scheduler)
    except (OSError, ValueError) as error:  # no scheduler there (OSError), an address Dask cannot read
        raise CampaignInputError(f"--scheduler {workers.scheduler}: cannot connect ({error}); check the address "
                                 "and that `dask scheduler` runs there") from error


def run_tasks(tasks: list[Task], campaign_dir: Path, workers: Workers = Workers(),
              log: Callable[[str], None] = print, meanwhile: Callable[[], object] | None = None,
              progress: Progress = QUIET) -> tuple[dict[Task, TaskOutcome], object]:
    """Runs the tasks on Dask, and ``meanwhile()`` here while they run; returns each task's outcome
    (a task that raised is "failed: ..." with its one-line error) and what ``meanwhile`` returned.
    ``progress``: a bar with done / running / failed / reused counts, or a line per finished run
    with the time left (default: none). CampaignInputError when the scheduler cannot be reached."""
    if not tasks:
        return {}, meanwhile() if meanwhile else None
    processes, threads = workers.local_sizes()
    environment = {"distributed.nanny.pre-spawn-environ.OMP_NUM_THREADS": threads,
                   "distributed.nanny.pre-spawn-environ.OMP_WAIT_POLICY": "passive"}
    with dask.config.set(environment):
        cluster, client = _connect(workers, processes)
    log(f"  {len(tasks)} runs on {workers.scheduler or f'a LocalCluster of {processes} worker processes'}, "
        f"{threads} OpenMP thread(s) each")
    outcomes: dict[Task, TaskOutcome] = {}
    meter = progress.meter("mpsval vv", len(tasks), unit="run", every=0.0)
    try:
        futures = {client.submit(val.execute, task, Path(campaign_dir), threads, pure=False, priority=_cost(task),
                                 key=f"{task.case}/{task.preset}/dx={task.dx:g}"): task
                   for task in sorted(tasks, key=_cost, reverse=True)}
        # the runs are reported as they finish, while meanwhile() (the verification) runs here
        with ThreadPoolExecutor(max_workers=1) as reporter:
            reporting = reporter.submit(_collect, futures, client, meter, outcomes)
            try:
                other = meanwhile() if meanwhile else None
            except BaseException:
                client.cancel(list(futures))  # so that the reporter ends now, not when the runs would have
                raise
            reporting.result()
    finally:
        meter.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return outcomes, other


def run(profile: Profile, out: Path, log: Callable[[str], None] = print, data_dir: Path | None = None,
        workers: Workers = Workers(), progress: Progress = QUIET) -> Path:
    """Runs the campaign, writes ``out/vv.nc``, then the report; returns the archive.
    ``data_dir`` holds the experimental series (None: the validation records "no reference series"
    where it needs them); ``log`` gets the campaign's stages, ``progress`` the runs' progress.
    CampaignInputError, before anything starts, when ``out`` cannot be written or the scheduler
    cannot be reached."""
    start = time.perf_counter()
    try:
        out = run_archive.output_directory(out)
    except run_archive.RequestError as error:
        raise CampaignInputError(str(error)) from error

    def stamp(line: str) -> None:
        log(f"  {time.perf_counter() - start:6.1f} s  {line}")

    def verification() -> dict[str, xr.Dataset]:
        log(f"mpsval vv --profile {profile.name}: consistency ratios")
        ratios = cv.consistency(sorted(profile.per_side), profile.re_over_l0)
        log("convergence study")
        errors = cv.convergence(cv.Levels(profile.per_side), profile.re_over_l0, log=stamp)
        log("momentum invariants")
        conv = cv.assess(xr.merge([errors, ratios]))
        conv["used_by_presets"] = ("operator", [", ".join(p for p in presets_using(str(conv.option.sel(operator=op)
                                                                                         .item()))
                                                          if p in profile.presets) for op in conv.operator.values],
                                   {"long_name": "presets of the campaign that use the operator (mpsval vv --strict)"})
        return {"convergence": conv, "conservation": conservation(profile.cloud_particles)}

    validation = profile.validation or {}
    if validation:
        log(f"validation against experiment: {', '.join(validation)} ({', '.join(profile.presets)}); reference data "
            f"{data_dir}; the runs start now and the verification runs here meanwhile")
    tasks = [t for name, runs in validation.items() for t in val.tasks_of(name, runs, runs.presets_of(profile.presets))]
    outcomes, groups = run_tasks(tasks, out, workers, log=stamp, meanwhile=verification, progress=progress)
    for name, runs in validation.items():
        groups.update(val.assemble_case(name, runs, runs.presets_of(profile.presets), profile.gates_of or profile.name,
                                        data_dir, out, outcomes))
    options = {key: _plain(value) for key, value in asdict(profile).items()}
    options["data_dir"] = str(data_dir)
    path = archive.write_vv_archive(out / ARCHIVE_NAME, groups, profile.name, options)
    page = report.write_report(path, out)
    log(f"wrote {path}, {page} and {out / report.MARKDOWN_NAME} in {time.perf_counter() - start:.0f} s")
    return path


def _plain(value):
    """A profile field as netCDF attribute material (nested mappings and dataclasses as text keys)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if value is None:
        return "none"
    return value
