"""Run directories: archive layout and CF structure, info, ParaView export, failure handling,
and kill -9 / --resume giving a bitwise identical run."""

import math
import os
import random
import signal
import subprocess
import sys
import textwrap
import time

import netCDF4
import numpy as np
import pytest
import xarray as xr

from mpsval.cases.schema import load_case
from mpsval.cli import main
from mpsval.io import run_archive as ra
from mpsval.method.simulate import simulate
from mpsval.method.step import Simulation, SimulationError

#: the step of SMALL_CASE's still tank: the default bound 0.01 H/U = 0.01 sqrt(H/(2 g)), H = 0.2 m
#: (1.0096 ms; the times below were 1 ms multiples while dt_max = 1 ms was the default)
SMALL_DT = 0.01 * math.sqrt(0.2 / (2 * 9.81))
SMALL_CASE = textwrap.dedent("""
    name = "small-tank"
    description = "coarse still-water tank for archive tests"
    dx = 0.02
    t_end = 0.3
    output_interval = 0.01
    method = "cmps-hs"
    [tank]
    width = 0.2
    height = 0.4
    [[fluid]]
    type = "rectangle"
    x0 = 0.0
    z0 = 0.0
    x1 = 0.2
    z1 = 0.2
    [[gauge]]
    name = "bottom"
    position = [0.1, 0.0]
    [[gauge]]
    name = "side"
    position = [0.2, 0.05]
    [wall_profile]
    x = 0.2
    fluid_side = "-x"
""")


@pytest.fixture(scope="module")
def case_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("case") / "small.toml"
    path.write_text(SMALL_CASE)
    return path


@pytest.fixture(scope="module")
def finished_run(case_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main(["run", str(case_file), "--out", str(out), "--t-end", "0.1"]) == 0
    return out


def test_run_directory_layout(finished_run):
    for name in (ra.PARTICLES, ra.PROBES, ra.CASE, ra.RUN, ra.LOG):
        assert (finished_run / name).is_file(), name
    assert list((finished_run / ra.CHECKPOINTS).glob("state_*.npz"))
    assert '"status": "complete"' in (finished_run / ra.RUN).read_text()


def test_particles_archive_is_cf_trajectory(finished_run):
    with xr.open_dataset(finished_run / ra.PARTICLES, decode_times=False) as ds:
        assert ds.attrs["Conventions"] == "CF-1.11, ACDD-1.3"
        assert ds.attrs["featureType"] == "trajectory"
        for attr in ("title", "summary", "source", "history", "references", "mpsval_options"):
            assert ds.attrs[attr]
        assert ds.attrs[ra.LAST_COMPLETE] == ds.sizes["time"] == 11  # every 10 steps from t = 0
        assert ds["particle"].attrs["cf_role"] == "trajectory_id"
        assert ds["kind"].attrs["flag_meanings"] == "fluid wall dummy"
        for name in ("x", "z", "u", "w", "p", "n"):
            assert ds[name].dtype == np.float32 and ds[name].dims == ("time", "particle")
        np.testing.assert_allclose(ds["time"].values[-1], 100 * SMALL_DT, rtol=1e-9)  # the first step past t_end
    with netCDF4.Dataset(finished_run / ra.PARTICLES) as raw:
        filters = raw["p"].filters()
        assert filters["zlib"] and filters["shuffle"] and filters["complevel"] == 1
        assert raw["p"].chunking() == [1, raw.dimensions["particle"].size]


def test_probes_archive_is_cf_timeseries(finished_run):
    with xr.open_dataset(finished_run / ra.PROBES, decode_times=False) as pr:
        assert pr.attrs["featureType"] == "timeSeries"
        assert pr.attrs["sampling_rule"] == "mean-within-radius"
        assert list(pr["station_name"].values) == ["bottom", "side"]
        assert pr.sizes["time"] == pr.attrs[ra.COMPLETE_RECORDS] == int(pr["step"].values[-1])
        assert np.all(np.diff(pr["time"].values) > 0)


def test_step_statistics_have_the_time_of_each_step(finished_run):
    with xr.open_dataset(finished_run / ra.PROBES, decode_times=False) as root, \
            xr.open_dataset(finished_run / ra.PROBES, group=ra.STATISTICS, decode_times=False) as stats:
        assert "time" in stats.indexes and stats["dt"].dims == ("time",)
        np.testing.assert_array_equal(stats["time"].values, root["time"].values)
        assert stats["time"].attrs == root["time"].attrs
        # each step's time is the previous step's plus its dt
        np.testing.assert_allclose(np.diff(stats["time"].values), stats["dt"].values[1:], rtol=1e-9)


def test_a_result_in_memory_holds_the_series_of_the_archive(finished_run, case_file):
    result = simulate(load_case(case_file), t_end=0.1)
    series = result.to_xarray()
    with ra.open_probes(finished_run) as archived:
        for name in [*series.data_vars, "step"]:
            np.testing.assert_array_equal(series[name].values, archived[name].values, err_msg=name)
            for attribute in ("long_name", "units"):
                assert series[name].attrs.get(attribute) == archived[name].attrs.get(attribute), (name, attribute)
        np.testing.assert_array_equal(series["time"].values, archived["time"].values)
        np.testing.assert_array_equal(series["station"].values, archived["station_name"].values)
    assert set(archived.data_vars) - set(series.data_vars) == {"station_name", "sampling_radius", "n_inactive"}
    # the wall profile's series, over the gauges' time, with the declaration on its height coordinate
    assert archived["wall_pressure"].dims == ("time", "wall_level") and archived["wall_force"].attrs["units"] == "N m-1"
    np.testing.assert_array_equal(series["wall_level"].values, archived["wall_level"].values)
    assert archived["wall_level"].attrs["initial_fluid_height"] == 0.2 and np.isfinite(archived["wall_force"]).all()
    assert series["time"].dtype == np.float64 and series["time"].attrs["units"] == "s"
    bottom = result.probe("bottom")
    assert isinstance(bottom, xr.DataArray) and bottom.dims == ("time",) and bottom.attrs["units"] == "Pa"
    np.testing.assert_array_equal(bottom.values, result.pressure[:, 0])
    np.testing.assert_array_equal(bottom["time"].values, result.times)
    assert bottom["time"].attrs == {"long_name": "simulated time since the start of the run", "units": "s"}
    with pytest.raises(ValueError, match="no gauge 'top'; the case's gauges: bottom, side"):
        result.probe("top")


def test_compliance_checker_finds_no_cf_errors(finished_run):
    from compliance_checker import runner as checker
    checker.CheckSuite.load_all_available_checkers()
    for name in (ra.PARTICLES, ra.PROBES):
        report = finished_run / f"{name}.json"
        passed, errors = checker.ComplianceChecker.run_checker(
            str(finished_run / name), ["cf:1.11"], verbose=0, criteria="normal", output_filename=str(report),
            output_format="json")
        assert not errors, report.read_text()
        assert passed, f"{name}: {report.read_text()[:2000]}"


def test_info_summarises_the_run(finished_run, capsys):
    assert main(["info", str(finished_run)]) == 0
    text = capsys.readouterr().out
    assert "status          complete" in text and "11 complete" in text and "gauge bottom" in text
    assert "wall profile    x = 0.2 m, 16 gauges from z = 0 to 0.3 m" in text and "wall force" in text


def test_export_vtk_reads_back_with_vtk(finished_run):
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    assert main(["export-vtk", str(finished_run), "--every", "5"]) == 0
    files = sorted((finished_run / "vtk").glob("snapshot_*.vtp"))
    assert [f.name for f in files] == ["snapshot_000000.vtp", "snapshot_000005.vtp", "snapshot_000010.vtp"]
    # step 100, the first past t_end = 0.1 s (0.1 s exactly at 1 ms)
    assert 'timestep="0.100963755"' in (finished_run / "vtk" / "run.pvd").read_text()
    polys = []
    for path in files:
        reader = vtk.vtkXMLPolyDataReader()
        reader.SetFileName(str(path))
        reader.Update()
        polys.append(reader.GetOutput())
    poly = polys[-1]
    with ra.open_particles(finished_run) as ds:
        last = ds.isel(time=10)
        # a 2-D run lies in VTK's x-z plane, y = 0, so that z is up in ParaView too
        points = vtk_to_numpy(poly.GetPoints().GetData())
        np.testing.assert_array_equal(points[:, 0], last["x"].values)
        np.testing.assert_array_equal(points[:, 1], 0.0)
        np.testing.assert_array_equal(points[:, 2], last["z"].values)
        velocity = vtk_to_numpy(poly.GetPointData().GetArray("velocity"))
        np.testing.assert_array_equal(velocity[:, 0], last["u"].values)
        np.testing.assert_array_equal(velocity[:, 1], 0.0)
        np.testing.assert_array_equal(velocity[:, 2], last["w"].values)
        np.testing.assert_array_equal(vtk_to_numpy(poly.GetPointData().GetArray("p")), last["p"].values)
        np.testing.assert_array_equal(vtk_to_numpy(poly.GetPointData().GetArray("kind")), ds["kind"].values)
        # the particle id of the archive, the same in every snapshot
        for each in polys:
            np.testing.assert_array_equal(vtk_to_numpy(each.GetPointData().GetArray("id")), ds["particle"].values)
    kind_names = poly.GetFieldData().GetAbstractArray("kind_names")
    assert [kind_names.GetValue(k) for k in range(kind_names.GetNumberOfValues())] == ["fluid", "wall", "dummy"]
    assert poly.GetNumberOfVerts() == poly.GetNumberOfPoints()


def test_plot_writes_pngs_from_the_archive(finished_run, capsys):
    assert main(["plot", str(finished_run), "--snapshot", "0", "--snapshot", "-1"]) == 0
    for name in ("probes.png", "snapshot_000000.png", "snapshot_000010.png"):
        data = (finished_run / "plots" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
    assert main(["plot", str(finished_run), "--snapshot", "99"]) == 2  # bad input, not a damaged archive
    assert "--snapshot 99 does not exist; the run has 11 complete snapshots" in capsys.readouterr().err


@pytest.fixture(scope="module")
def dry_run(tmp_path_factory):
    """The Lobovsky dam break at dx = 2 cm for 50 ms: the front is still far from the wall gauges."""
    out = tmp_path_factory.mktemp("runs") / "dry"
    assert main(["run", "dam-break-lobovsky", "--dx", "0.02", "--t-end", "0.05", "--out", str(out)]) == 0
    return out


def test_a_gauge_that_never_got_wet_says_so(dry_run, finished_run, capsys, monkeypatch, tmp_path):
    from matplotlib.figure import Figure

    legends = []  # the legend of every figure saved
    save = Figure.savefig

    def recording(figure, *args, **kwargs):
        legends.extend([text.get_text() for text in axes.get_legend().get_texts()]
                       for axes in figure.axes if axes.get_legend() is not None)
        return save(figure, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", recording)
    sensors = [f"sensor{k}" for k in range(1, 5)]
    with ra.open_probes(dry_run) as probes:
        assert list(probes["station_name"].values) == sensors and not probes[ra.FLUID_COUNT].values.any()
    with ra.open_probes(finished_run) as probes:
        assert probes[ra.FLUID_COUNT].values.min() > 0  # a still tank: both gauges under water
    for run in (dry_run, finished_run):
        assert main(["info", str(run)]) == 0
        assert main(["plot", str(run), "--out", str(tmp_path / run.name)]) == 0
    lines = capsys.readouterr().out.splitlines()
    gauges = [line for line in lines if line.startswith("gauge ")]
    assert gauges[:4] == [f"gauge {name:<10} dry throughout (no fluid within its radius)" for name in sensors]
    assert [line.split()[:3] for line in gauges[4:]] == [["gauge", "bottom", "max"], ["gauge", "side", "max"]]
    assert legends == [[f"{name} (dry throughout)" for name in sensors], ["bottom", "side"]]


def test_existing_run_is_never_overwritten(finished_run, case_file, capsys):
    before = (finished_run / ra.PARTICLES).stat().st_mtime_ns
    assert main(["run", str(case_file), "--out", str(finished_run)]) == 2
    assert "already holds a run; use --resume" in capsys.readouterr().err
    assert (finished_run / ra.PARTICLES).stat().st_mtime_ns == before


def failing_step(fail_at):
    original = Simulation.step

    def step(self):
        if self.step_index + 1 == fail_at:
            raise SimulationError("the state contains NaN or Inf (injected)", self.step_index + 1, self.time)
        return original(self)
    return step


def test_blow_up_stops_with_one_line_and_keeps_snapshots(case_file, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(Simulation, "step", failing_step(35))
    out = tmp_path / "run"
    assert main(["run", str(case_file), "--out", str(out), "--quiet"]) == 1  # no progress lines among the error's
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "step 35" in err[0] and "NaN" in err[0] and "complete snapshot" in err[0]
    with ra.open_particles(out) as ds:
        assert ds.sizes["time"] == 4  # t = 0, 0.01, 0.02, 0.03 were complete before step 35
        assert np.isfinite(ds["p"].values).all()
    assert '"status": "failed"' in (out / ra.RUN).read_text()


def test_full_disk_stops_with_one_line_and_keeps_snapshots(case_file, tmp_path, capsys, monkeypatch):
    original = ra.RunWriter.snapshot

    def snapshot(self, output_time):
        if self.snapshots == 3:
            raise OSError(28, "No space left on device")
        original(self, output_time)
    monkeypatch.setattr(ra.RunWriter, "snapshot", snapshot)
    out = tmp_path / "run"
    assert main(["run", str(case_file), "--out", str(out), "--quiet"]) == 1  # no progress lines among the error's
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and "--resume" in err[0]
    with ra.open_particles(out) as ds:
        assert ds.sizes["time"] == 3


def test_unwritable_output_is_refused(case_file, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["run", str(case_file), "--out", str(blocker / "run")]) == 1
    assert "cannot create the run directory" in capsys.readouterr().err


def test_particles_leaving_the_domain_stop_or_are_deactivated(tmp_path, capsys):
    # a dam break whose surge runs out of a domain that ends at x = 0.5 m, inside the 1 m tank
    text = textwrap.dedent("""
        name = "short-domain"
        dx = 0.02
        t_end = 0.3
        output_interval = 0.05
        domain = [-0.1, -0.1, 0.5, 0.3]
        [tank]
        width = 1.0
        height = 0.3
        [[fluid]]
        type = "rectangle"
        x0 = 0.0
        z0 = 0.0
        x1 = 0.2
        z1 = 0.2
    """)
    path = tmp_path / "short.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "stop")]) == 1
    assert "left the domain" in capsys.readouterr().err
    assert main(["run", str(path), "--out", str(tmp_path / "deactivate"), "--on-leave", "deactivate"]) == 0
    with ra.open_probes(tmp_path / "deactivate") as pr:
        assert int(pr["n_inactive"].values[-1]) > 0


#: the run that test_kill_9_then_resume_is_bitwise_identical kills: 50 snapshots with a checkpoint each,
#: so that a kill between 10 % and 80 % of its steps falls between checkpoints of a running process
KILLED_RUN_T_END = "0.5"


def run_command(case_file, out, *extra):
    env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="passive")
    return [sys.executable, "-m", "mpsval.cli", "run", str(case_file), "--out", str(out), "--checkpoint-every", "1",
            "--t-end", KILLED_RUN_T_END, *extra], env


TIME_VARIABLES = ("time", "step", "output_time", "x", "z", "u", "w", "p", "n", "free_surface")


def read_all(run_dir):
    with ra.open_particles(run_dir) as ds, ra.open_probes(run_dir) as pr:
        return ({name: ds[name].values.copy() for name in ds.data_vars} | {"time": ds["time"].values.copy()},
                {name: pr[name].values.copy() for name in pr.data_vars} | {"time": pr["time"].values.copy()})


def newest_checkpoint_step(run_dir) -> int:
    """Step of the newest checkpoint (state_<step>.npz, written by rename), or -1."""
    steps = [int(path.stem.split("_")[1]) for path in (run_dir / ra.CHECKPOINTS).glob("state_*.npz")]
    return max(steps, default=-1)


@pytest.mark.slow
def test_kill_9_then_resume_is_bitwise_identical(case_file, tmp_path):
    command, env = run_command(case_file, tmp_path / "reference")
    subprocess.run(command, env=env, check=True, capture_output=True)
    reference_particles, reference_probes = read_all(tmp_path / "reference")
    total_steps = len(reference_probes["time"])  # one probe record per step
    rng = random.Random(2026)
    interrupted = 0
    for attempt in range(5):
        out = tmp_path / f"killed{attempt}"
        command, env = run_command(case_file, out)
        process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # the kill falls at a random point of the run's progress, not of the wall clock, so that a
        # slow or busy machine moves it no nearer the start or the end: once a checkpoint at or
        # past a random step (10-80 % of the run) exists, then after up to 20 ms more (somewhere
        # in a step, a snapshot or a checkpoint write)
        target = rng.uniform(0.1, 0.8) * total_steps
        while process.poll() is None and newest_checkpoint_step(out) < target:
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.02))
        process.send_signal(signal.SIGKILL)
        process.wait()
        if (out / ra.PARTICLES).exists():
            # whatever was complete when it died is readable and equals the reference
            particles, _ = read_all(out)
            count = len(particles["time"])
            interrupted += count < len(reference_particles["time"])
            for name, values in particles.items():
                reference = reference_particles[name]
                expected = reference[:count] if name in TIME_VARIABLES else reference
                np.testing.assert_array_equal(values, expected, err_msg=name)
            resume, env = run_command(case_file, out, "--resume")
            # a resume continues the run as created: no CASE, no --t-end (the archive holds it)
            resume = [part for part in resume if part not in (str(case_file), "--t-end", KILLED_RUN_T_END)]
            subprocess.run(resume, env=env, check=True, capture_output=True)
        else:
            subprocess.run(command, env=env, check=True, capture_output=True)
        particles, probes = read_all(out)
        for name, values in reference_particles.items():
            np.testing.assert_array_equal(particles[name], values, err_msg=f"attempt {attempt}: {name}")
        for name, values in reference_probes.items():
            np.testing.assert_array_equal(probes[name], values, err_msg=f"attempt {attempt}: probes {name}")
    assert interrupted == 5, f"only {interrupted} of 5 kills hit a running simulation"


@pytest.fixture(scope="module")
def run_3d(tmp_path_factory):
    """The built-in 3-D still box at dx = 2 cm (5116 particles) for 5 steps."""
    out = tmp_path_factory.mktemp("runs") / "box3d"
    assert main(["run", "hydrostatic-3d", "--dx", "0.02", "--t-end", "0.005", "--out", str(out)]) == 0
    return out


def test_a_3d_run_archives_x_y_z_and_exports_3d_points(run_3d):
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    from mpsval.cases import build
    from mpsval.cases.builtin import builtin_case
    from mpsval.cases.geometry import wall_layers
    from mpsval.method.options import method_options

    case = builtin_case("hydrostatic-3d")
    built = build(case, 0.02, wall_layers(method_options(case.method).re_max_over_l0))
    with ra.open_particles(run_3d) as ds, ra.open_probes(run_3d) as pr:
        first = ds.isel(time=0)
        for axis, name in enumerate(("x", "y", "z")):
            np.testing.assert_array_equal(first[name].values, built.pos[:, axis].astype(np.float32))
        assert {"u", "v", "w"} <= set(ds.variables)
        assert (float(pr["station_x"][0]), float(pr["station_y"][0]), float(pr["station_z"][0])) == (0.1, 0.05, 0.0)
        last = ds.isel(time=-1)
        assert main(["export-vtk", str(run_3d)]) == 0
        reader = vtk.vtkXMLPolyDataReader()
        reader.SetFileName(str(sorted((run_3d / "vtk").glob("snapshot_*.vtp"))[-1]))
        reader.Update()
        poly = reader.GetOutput()
        points = vtk_to_numpy(poly.GetPoints().GetData())
        velocity = vtk_to_numpy(poly.GetPointData().GetArray("velocity"))
        for axis, (name, component) in enumerate(zip("xyz", "uvw", strict=True)):
            np.testing.assert_array_equal(points[:, axis], last[name].values)
            np.testing.assert_array_equal(velocity[:, axis], last[component].values)
    assert main(["plot", str(run_3d)]) == 0
    assert (run_3d / "plots" / "snapshot_000001.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_3d_snapshot_shows_the_fluid_middle_slice():
    from mpsval.io.plots import mid_slice

    # five fluid planes y = 0.01 ... 0.09 (one particle of the middle one moved by 0.4 dx) and the walls at
    # -0.01 and 0.11: the middle plane alone
    y = np.array([-0.01, 0.01, 0.03, 0.05, 0.05, 0.058, 0.07, 0.09, 0.11])
    fluid = np.array([False, True, True, True, True, True, True, True, False])
    shown, centre = mid_slice(y, fluid, 0.02)
    assert centre == 0.05 and shown.tolist() == [False, False, False, True, True, True, False, False, False]
    # an even count of planes: one of the two middle ones, not the empty gap between them
    shown, centre = mid_slice(y[1:5], fluid[1:5], 0.02)
    assert centre in (0.03, 0.05) and np.count_nonzero(shown) >= 1
