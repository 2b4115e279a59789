"""The campaign's runs as Dask tasks: each into its own archive, reused by key, failures
reported and not fatal; the three-grid study wired on the validation groups."""

from __future__ import annotations

import dataclasses
import io
import itertools
import math
import os
import re
import threading

import numpy as np
import pytest
import xarray as xr

from mpsval.cases.builtin import builtin_case
from mpsval.io import task_archive as ta
from mpsval.io.progress import Progress
from mpsval.kernels.constants import KIND_FLUID
from mpsval.method.simulate import simulate
from mpsval.method.step import SimulationError
from mpsval.vv import campaign, reference_data, tasks, validation
from mpsval.vv.tasks import RunRecord, Task

RUNS = validation.CaseRuns((0.04,), 1.0, max_steps=3)


def _mtimes(paths):
    return [os.stat(p).st_mtime_ns for p in paths]


def test_a_two_task_campaign_runs_on_two_worker_processes_and_a_rerun_runs_nothing(tmp_path):
    work = validation.tasks_of("hydrostatic", RUNS, ("mps", "cmps"))
    outcomes, meanwhile = campaign.run_tasks(work, tmp_path, campaign.Workers(processes=2, threads=1),
                                             log=lambda line: None, meanwhile=lambda: "verification")
    assert meanwhile == "verification"
    assert {t: o.status for t, o in outcomes.items()} == dict.fromkeys(work, ta.COMPLETE)
    assert not any(o.reused for o in outcomes.values())
    paths = [tmp_path / t.archive for t in work]
    for path in paths:
        attrs = ta.task_attributes(path)
        assert attrs["worker"].endswith(f"pid {int(attrs['worker'].split()[-1])}")
        assert int(attrs["worker"].split()[-1]) != os.getpid()  # ran in a worker process, not here
        assert attrs["steps"] == 3 and attrs["omp_threads_of_run"] == 1
    before = _mtimes(paths)
    again, _ = campaign.run_tasks(work, tmp_path, campaign.Workers(processes=2, threads=1), log=lambda line: None)
    assert all(o.reused for o in again.values())
    assert _mtimes(paths) == before  # nothing was rewritten
    groups = validation.assemble_case("hydrostatic", RUNS, ("mps", "cmps"), "test", None, tmp_path, again)
    ds = groups["validation/hydrostatic"]
    assert list(ds.status.values.ravel()) == [ta.COMPLETE, ta.COMPLETE]
    assert list(ds.task_archive.values.ravel()) == [str(t.archive) for t in work]


@pytest.mark.parametrize("profile", sorted(campaign.PROFILES))
def test_every_three_grid_study_of_a_profile_refines_by_the_gci_s_ratio(profile):
    # the bug: the full profile's 3-D box at 13.3 and 8.9 mm (ratio 1.494) failed its study after all its runs
    from mpsval.vv import gci

    for case, runs in campaign.PROFILES[profile].validation.items():
        dx = sorted(runs.resolutions)
        for fine, coarse in itertools.pairwise(dx):
            assert coarse / fine >= gci.MIN_REFINEMENT_RATIO * (1.0 - gci.RATIO_ROUNDING), (case, fine, coarse)


class Assembled(Exception):
    """Raised by the stand-in for assemble_case below, with the profile name the rows were to follow."""


@pytest.mark.parametrize(("gates_of", "gated_as"), [("full", "full"), ("", "full-hydrostatic-3d")])
def test_a_campaign_of_some_of_the_full_profile_s_runs_gates_its_rows_as_the_full_profile(gates_of, gated_as,
                                                                                         tmp_path, monkeypatch):
    # benchmarks/full_finest.py: its rows gate as the full profile's (the 3-D field error is gated there alone)
    def assemble(name, runs, presets, profile, *rest):
        raise Assembled(profile)
    monkeypatch.setattr(campaign, "run_tasks", lambda *args, **kwargs: ({}, {}))
    monkeypatch.setattr(campaign.val, "assemble_case", assemble)
    profile = dataclasses.replace(campaign.PROFILES["quick"], name="full-hydrostatic-3d", gates_of=gates_of,
                                  validation={"hydrostatic-3d": campaign.FULL_VALIDATION["hydrostatic-3d"]})
    with pytest.raises(Assembled) as raised:
        campaign.run(profile, tmp_path, log=lambda line: None)
    assert raised.value.args == (gated_as,)


class WatchedStream(io.StringIO):
    """stderr of the progress lines; ``reported`` is set at the first line."""

    def __init__(self):
        super().__init__()
        self.reported = threading.Event()

    def write(self, text):
        written = super().write(text)
        if "\n" in text:
            self.reported.set()
        return written


def test_runs_are_reported_as_they_finish_while_the_verification_still_runs(tmp_path):
    # the bug: no run was reported before meanwhile() (the verification, 40 min in the full
    # profile) returned, so the campaign showed no progress for that long. A line per finished
    # run: which run, k of n, its wall time, the campaign's so far and the time left
    stream = WatchedStream()
    work = [Task("hydrostatic", "mps", 0.04, 1.0, 3)]
    _, seen = campaign.run_tasks(work, tmp_path, campaign.Workers(processes=1, threads=1), log=lambda line: None,
                                 meanwhile=lambda: stream.reported.wait(timeout=120),
                                 progress=Progress("lines", stream=stream))
    assert seen
    assert re.fullmatch(r"mpsval vv: \[1/1\] hydrostatic mps dx = 0\.04 m: complete in \d+\.\d s; \d+ s wall so far, "
                        r"ETA 0 s\n", stream.getvalue()), stream.getvalue()


def test_the_time_left_follows_the_cost_of_the_runs_and_reused_runs_take_none(tmp_path):
    # one worker runs the costlier run first (t_end / dx^3: 8 times the other's); a clock of 80 s
    # per reading puts the first line at 80 s, with 1/9 of the cost left: 10 s (by the count of
    # runs it would be 80 s). A rerun reuses both: a reused run says nothing of the time the other
    # takes (counted as done work, it would make that 10 s), and once both are in nothing is left
    work = [Task("hydrostatic", "mps", 0.08, 1.0, 3), Task("hydrostatic", "mps", 0.04, 1.0, 3)]
    lines = []
    for _ in range(2):
        stream, clock = io.StringIO(), iter(range(0, 1000, 80)).__next__
        campaign.run_tasks(work, tmp_path, campaign.Workers(processes=1, threads=1), log=lambda line: None,
                           progress=Progress("lines", stream=stream, clock=clock))
        lines.append(stream.getvalue().splitlines())
    first, second = lines[0]
    assert first.startswith("mpsval vv: [1/2] hydrostatic mps dx = 0.04 m: complete in ") and \
        first.endswith("; 80 s wall so far, ETA 10 s"), lines
    assert second.startswith("mpsval vv: [2/2] hydrostatic mps dx = 0.08 m: complete in ") and \
        second.endswith("; 160 s wall so far, ETA 0 s"), lines
    assert [line.partition(" m: ")[2] for line in lines[1]] == [
        "complete (reused); 80 s wall so far, ETA unknown", "complete (reused); 160 s wall so far, ETA 0 s"], lines


def test_a_failing_verification_stops_the_campaign_without_waiting_for_its_runs(tmp_path):
    long_run = Task("hydrostatic", "mps", 0.01, 60.0)  # minutes of work: it must not be waited for

    def verification():
        raise RuntimeError("planted")

    with pytest.raises(RuntimeError, match="planted"):
        campaign.run_tasks([long_run], tmp_path, campaign.Workers(processes=1, threads=1), log=lambda line: None,
                           meanwhile=verification)
    assert not (tmp_path / long_run.archive).exists()


def test_a_task_that_raises_is_reported_with_its_error_and_the_others_finish(tmp_path):
    good, bad = Task("hydrostatic", "mps", 0.04, 1.0, 3), Task("hydrostatic", "no-such-preset", 0.04, 1.0, 3)
    outcomes, _ = campaign.run_tasks([good, bad], tmp_path, campaign.Workers(processes=1, threads=1),
                                  log=lambda line: None)
    assert outcomes[good].status == ta.COMPLETE
    assert outcomes[bad].status.startswith("failed: ") and "no-such-preset" in outcomes[bad].status
    assert "\n" not in outcomes[bad].status
    ds = validation.assemble_case("hydrostatic", RUNS, ("mps", "no-such-preset"), "test", None, tmp_path,
                                  outcomes)["validation/hydrostatic"]
    assert ds.status.sel(preset="no-such-preset").item() == outcomes[bad].status
    assert np.isnan(ds.simulated.sel(preset="no-such-preset")).all()
    assert np.isfinite(ds.simulated.sel(preset="mps", metric="rms_velocity_end")).all()


def test_a_run_that_fails_is_archived_with_its_error_and_reused(tmp_path, monkeypatch):
    def blow_up(*args, **kwargs):
        raise SimulationError("NaN in the pressure", 2, 0.002)
    monkeypatch.setattr(tasks, "simulate", blow_up)
    task = Task("hydrostatic", "mps", 0.04, 1.0, 3)
    first = validation.execute(task, tmp_path)
    assert first.status == "failed: step 2, t = 0.002 s: NaN in the pressure" and not first.reused
    assert validation.execute(task, tmp_path).reused  # the same code fails the same way
    ds = validation.assemble_case("hydrostatic", RUNS, ("mps",), "test", None, tmp_path, {task: first})
    assert ds["validation/hydrostatic"].status.item() == first.status
    assert np.isnan(ds["validation/hydrostatic"].simulated).all()


def test_the_key_follows_what_decides_the_result(tmp_path, monkeypatch):
    base = Task("hydrostatic", "mps", 0.04, 1.0, 3)
    assert base.key() == Task("hydrostatic", "mps", 0.04, 1.0, 3).key()
    for other in (Task("hydrostatic", "cmps", 0.04, 1.0, 3), Task("hydrostatic", "mps", 0.05, 1.0, 3),
                  Task("hydrostatic", "mps", 0.04, 2.0, 3), Task("hydrostatic", "mps", 0.04, 1.0, 4),
                  Task("surge-front", "mps", 0.04, 1.0, 3)):
        assert other.key() != base.key(), other
    key = base.key()
    assert not validation.execute(base, tmp_path).reused and validation.execute(base, tmp_path).reused
    monkeypatch.setattr(tasks, "solver_fingerprint", lambda: "another solver")
    assert base.key() != key and not validation.execute(base, tmp_path).reused  # a changed solver reruns


def test_the_archive_reads_back_what_the_run_computed(tmp_path):
    task = Task("dam-break-lobovsky", "cmps", 0.05, 1.0, 6)
    validation.execute(task, tmp_path)
    record = RunRecord.read(tmp_path / task.archive)
    case = builtin_case(task.case)
    measurements = tasks.Measurements(validation.SPECS[task.case].measure(case, task.dx))
    result = simulate(case, task.preset, task.dx, task.t_end, max_steps=6, progress=measurements)
    np.testing.assert_array_equal(record.times, result.times)
    np.testing.assert_array_equal(record.probe("sensor1"), result.probe("sensor1").values)
    np.testing.assert_array_equal(record.samples, measurements.array())
    assert record.samples.shape[1] == 5  # t and the four level gauges
    last = result.snapshots[-1]
    np.testing.assert_allclose(record.final_vel, last.vel, rtol=1e-6, atol=1e-7)  # float32 snapshots
    np.testing.assert_array_equal(record.final_fluid, last.active & (result.kind == KIND_FLUID))
    assert record.final_fluid.sum() == np.count_nonzero(result.kind == KIND_FLUID)
    archived = ta.read_task_archive(tmp_path / task.archive)
    for name in ("kinetic_energy", "potential_energy", "wall_work"):
        np.testing.assert_array_equal(archived[name].values, [getattr(s, name) for s in result.stats], err_msg=name)
        assert archived[name].units == "J m-1"
    # the 0.6 m x 0.3 m column, whole particles: its PE above the bed is rho g H^2 W / 2
    assert float(archived.energy_scale) == pytest.approx(case.rho * 9.81 * 0.3**2 * 0.6 / 2, rel=1e-12)


def _validation_group(values: dict[str, list[float]], resolutions) -> xr.Dataset:
    presets = list(values)
    simulated = np.array([[values[p] for p in presets]])
    return xr.Dataset({"simulated": (("metric", "preset", "resolution"), simulated),
                       "unit": ("metric", ["s"])},
                      coords={"metric": ["peak"], "preset": presets, "resolution": resolutions},
                      attrs={"case": "synthetic"})


def test_solution_verification_takes_the_three_finest_runs_of_each_preset():
    h = np.array([0.03, 0.0025, 0.01, 0.005])  # any order; the finest three are 0.0025, 0.005, 0.01
    second_order = list(1.0 + 4.0 * h ** 2)
    alternating = [0.0, 1.0, 1.2, 0.9]  # phi(0.0025, 0.005, 0.01) = 1.0, 0.9, 1.2: the differences alternate
    sv = validation.solution_verification(_validation_group({"a": second_order, "b": alternating}, h), ("peak",))
    a = sv.sel(preset="a", quantity="peak")
    assert float(a.observed_order) == pytest.approx(2.0, abs=1e-9)
    assert float(a.phi_ext21) == pytest.approx(1.0, abs=1e-12)
    assert (float(a.h1), float(a.h2), float(a.h3)) == (0.0025, 0.005, 0.01)
    b = sv.sel(preset="b", quantity="peak")
    assert sv.convergence_class.attrs["flag_meanings"].split()[int(b.convergence_class)] == "oscillatory"
    assert math.isfinite(float(a.gci_fine21)) and sv.quantity_units.sel(quantity="peak").item() == "s"


def test_mpsval_vv_writes_the_runs_the_groups_and_the_three_grid_study(vv_run):
    from mpsval.io.vv_archive import read_vv_archive
    tree = read_vv_archive(vv_run / campaign.ARCHIVE_NAME)
    ds = tree["validation/hydrostatic"].to_dataset()
    assert ds.status.size == 15 and set(ds.status.values.ravel()) == {ta.COMPLETE}
    for path in ds.task_archive.values.ravel():
        assert ta.task_attributes(vv_run / str(path))["status"] == ta.COMPLETE
    sv = tree["solution_verification/hydrostatic"].to_dataset()
    assert sv.preset.values.tolist() == list(campaign.PRESETS)
    assert sv.quantity.values.tolist() == list(validation.SPECS["hydrostatic"].gci_metrics)
    np.testing.assert_array_equal(sv.h1.values, 0.0266)
    field = ds.simulated.sel(metric="field_error")
    np.testing.assert_array_equal(sv.phi3.sel(quantity="field_error").values, field.sel(resolution=0.06).values)


def test_runs_go_to_an_existing_scheduler_when_given_one(tmp_path):
    from distributed import LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        task = Task("hydrostatic", "mps", 0.04, 1.0, 3)
        outcomes, _ = campaign.run_tasks([task], tmp_path, campaign.Workers(scheduler=cluster.scheduler_address),
                                         log=lambda line: None)
        assert outcomes[task].status == ta.COMPLETE
        assert cluster.status.name == "running"  # run_tasks closed its client, not the user's cluster
    assert ta.task_attributes(tmp_path / task.archive)["status"] == ta.COMPLETE


def test_the_report_of_a_case_without_gauges_shows_its_snapshots(vv_run):
    page = (vv_run / "report.md").read_text()
    assert "The case has no pressure gauge: no pressure history at dx = 0.0365 m." in page
    assert (vv_run / "plots" / "snapshots_surge-front_dx0.0365.png").stat().st_size > 0


def test_the_report_draws_every_case_s_gated_metrics_against_dx_and_its_histories(vv_run):
    from mpsval.io.vv_archive import read_vv_archive
    page = (vv_run / "report.md").read_text()
    validation = read_vv_archive(vv_run / campaign.ARCHIVE_NAME)["validation"]
    assert set(validation.children) == {"hydrostatic", "surge-front"}
    # the surge front's reference is the Martin & Moyce series of the data directory; without it
    # its rows have no reference and so no band (the hydrostatic answer is exact, always there)
    with_reference = {"hydrostatic"} | ({"surge-front"} if reference_data.data_dir() is not None else set())
    for case, node in validation.children.items():
        ds = node.to_dataset()
        banded = (ds.gated.values == 1) & np.isfinite(ds.reference.values)
        assert not np.isnan(ds.band_high.values[banded]).any(), case
        assert banded.any() == (case in with_reference), case
        assert (vv_run / "plots" / f"metrics_{case}.png").stat().st_size > 10_000
        assert f"](plots/metrics_{case}.png)" in page
    for dx in (0.06, 0.04, 0.0266):  # the case with a gauge: a history at every resolution
        assert (vv_run / "plots" / f"history_hydrostatic_dx{dx:g}.png").stat().st_size > 10_000
        assert f"](plots/history_hydrostatic_dx{dx:g}.png)" in page
