"""Every error path of the command line: one line on stderr, exit 2 for bad input and 1 for a
failure, no traceback, and nothing written where nothing should be; and what else a run puts on
stderr: its progress (a bar on a terminal, lines elsewhere, none with --quiet). Tests that count
the lines on stderr after a run pass --quiet: a run outlasting --progress-every adds lines."""

import fcntl
import io
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios

import pytest
from test_run_archive import SMALL_CASE, SMALL_DT

from mpsval import runner
from mpsval.cases.builtin import builtin_names
from mpsval.cli import main
from mpsval.io import run_archive as ra
from mpsval.io.progress import Progress

# the archive tests' tank, shorter: 332 particles, 50 steps of SMALL_DT (1.0096 ms)
CASE = SMALL_CASE.replace("t_end = 0.3", "t_end = 0.05")


@pytest.fixture(scope="module")
def case_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("case") / "tank.toml"
    path.write_text(CASE)
    return path


@pytest.fixture(scope="module")
def finished(case_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "done"
    assert main(["run", str(case_file), "--out", str(out)]) == 0
    return out


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


BAD_INPUT = {
    "run without CASE": (["run", "--out", "{tmp}/x"], "CASE is required"),
    "zero threads": (["run", "{case}", "--threads", "0", "--out", "{tmp}/x"], "--threads: 0 is out of range"),
    "zero checkpoint interval": (["run", "{case}", "--checkpoint-every", "0", "--out", "{tmp}/x"],
                                 "--checkpoint-every: 0 is out of range"),
    "negative checkpoint interval": (["run", "{case}", "--checkpoint-every", "-1", "--out", "{tmp}/x"],
                                     "--checkpoint-every: -1 is out of range"),
    "zero progress interval": (["run", "{case}", "--progress-every", "0", "--out", "{tmp}/x"],
                               "--progress-every: 0 is out of range; it must be a finite number > 0"),
    "progress interval not a number": (["run", "{case}", "--progress-every", "often", "--out", "{tmp}/x"],
                                       "--progress-every: 'often' is not a number"),
    "resume with --dx": (["run", "--resume", "--out", "{run}", "--dx", "0.01"], "takes no --dx"),
    "resume with a CASE": (["run", "{case}", "--resume", "--out", "{run}"], "takes no CASE"),
    "resume with --t-end and --option": (["run", "--resume", "--out", "{run}", "--t-end", "1", "--option", "beta=0.9"],
                                         "takes no --t-end, --option"),
    "extend without resume": (["run", "{case}", "--extend-t-end", "1", "--out", "{tmp}/x"],
                              "--extend-t-end continues a finished run"),
    "resume of a complete run": (["run", "--resume", "--out", "{run}"], "is complete at t_end = 0.05 s"),
    "extension that is no later": (["run", "--resume", "--out", "{run}", "--extend-t-end", "0.04"],
                                   "must be later than the run's t_end"),
    "export-vtk of a missing directory": (["export-vtk", "{tmp}/x"], "is not a run directory: it does not exist"),
    "plot of a directory that is no run": (["plot", "{tmp}"], "holds no particles.nc"),
    "info of a missing directory": (["info", "{tmp}/x"], "is not a run directory"),
    "plot of a snapshot the run has not": (["plot", "{run}", "--snapshot", "999"], "--snapshot 999 does not exist"),
    "plot into a file": (["plot", "{run}", "--out", "{case}"], "exists and is not a directory"),
    "export-vtk into a file": (["export-vtk", "{run}", "--out", "{case}"], "exists and is not a directory"),
    "unknown subcommand": (["frobnicate"], "invalid choice"),
    "cases --show of a name that is no built-in case": (
        ["cases", "--show", "tanc"], f"--show 'tanc' is no built-in case; built-in cases: {', '.join(builtin_names())}"),
}


@pytest.mark.parametrize("label", sorted(BAD_INPUT))
def test_bad_input_exits_2_in_one_line_and_writes_nothing(label, case_file, finished, tmp_path, capsys):
    argv, message = BAD_INPUT[label]
    argv = [a.format(tmp=tmp_path, case=case_file, run=finished) for a in argv]
    digest = ra.trusted_digest(finished)
    listing = sorted(p.name for p in tmp_path.iterdir())
    try:
        status = main(argv)
    except SystemExit as exit:  # argparse's own exit
        status = exit.code
    assert status == 2
    assert message in one_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == listing and ra.trusted_digest(finished) == digest


def test_out_at_a_directory_of_other_files_is_refused_and_they_are_kept(case_file, tmp_path, capsys):
    # catches: a run that writes into a directory of the user's own files (a probes.nc there was
    # overwritten); an empty directory stays a valid --out (the finished fixture runs into a new one)
    (tmp_path / "probes.nc").write_bytes(b"the user's own")
    assert main(["run", str(case_file), "--out", str(tmp_path)]) == 2
    assert "holds files that are not a run (probes.nc)" in one_line(capsys)
    assert [p.name for p in tmp_path.iterdir()] == ["probes.nc"]
    assert (tmp_path / "probes.nc").read_bytes() == b"the user's own"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["run", str(case_file), "--out", str(empty), "--t-end", "0.002"]) == 0


def test_a_case_without_walls_says_so(case_file, tmp_path, capsys):
    # catches: a case with no [tank] and no [[wall]] running with no walls without a word (the
    # elliptic drop is such a case, on purpose), and the note given to a case with a tank
    assert main(["run", "elliptic-drop", "--t-end", "0.0002", "--out", str(tmp_path / "drop")]) == 0
    assert "has no [tank] and no [[wall]]: its fluid has no walls" in capsys.readouterr().err
    assert main(["run", str(case_file), "--t-end", "0.002", "--out", str(tmp_path / "tank")]) == 0
    assert "no walls" not in capsys.readouterr().err


def test_a_run_without_its_case_file_is_refused_both_ways_without_pointing_at_the_other(case_file, tmp_path,
                                                                                      capsys):
    # catches: the resume telling the user to rerun and the rerun telling them to resume, once the
    # run's case.toml is gone
    out = tmp_path / "run"
    assert main(["run", str(case_file), "--out", str(out), "--t-end", "0.002", "--quiet"]) == 0
    (out / ra.CASE).unlink()
    assert main(["run", "--resume", "--out", str(out), "--extend-t-end", "0.004"]) == 2
    message = one_line(capsys)
    assert "case.toml is missing, so it cannot be resumed" in message and "without --resume" not in message
    assert main(["run", str(case_file), "--out", str(out)]) == 2
    message = one_line(capsys)
    assert "case.toml is missing; choose another --out" in message and "use --resume" not in message


def test_edited_case_is_refused_on_resume_with_how_to_start_anew(case_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(case_file), "--out", str(out), "--t-end", "0.03", "--quiet"]) == 0
    archive = (out / ra.PARTICLES).read_bytes(), (out / ra.PROBES).read_bytes()
    case = out / ra.CASE
    written = case.read_text()
    case.write_text(written.replace("[options]\n", "[options]\ncourant = 0.1\n"))
    assert case.read_text() != written
    assert main(["run", "--resume", "--out", str(out), "--extend-t-end", "0.05"]) == 2
    line = one_line(capsys)
    assert "case.toml changed since the run was created" in line and f"mpsval run {case} --out NEW_DIR" in line
    case.write_text("name = = broken")  # malformed: refused the same way, not as a TOML traceback
    assert main(["run", "--resume", "--out", str(out), "--extend-t-end", "0.05"]) == 2
    assert "changed since the run was created" in one_line(capsys)
    assert ((out / ra.PARTICLES).read_bytes(), (out / ra.PROBES).read_bytes()) == archive


def test_extending_t_end_is_recorded_in_the_history(case_file, tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(case_file), "--out", str(out), "--t-end", "0.03"]) == 0
    assert main(["run", "--resume", "--out", str(out), "--extend-t-end", "0.05"]) == 0
    particles, _ = ra.open_run(out)
    assert particles.attrs["mpsval_t_end"] == 0.05 and "t_end extended from 0.03 s to 0.05 s" in particles.attrs["history"]
    assert particles.sizes["time"] == 6 and abs(float(particles["time"][-1]) - 0.05) < 0.5e-3  # dt = 1e-3 s


def test_memory_estimate_refuses_before_writing(case_file, tmp_path, capsys, monkeypatch):
    # a machine with 1 MB available: 332 particles x 5000 bytes = 1.7 MB must be refused
    monkeypatch.setattr(runner, "available_memory", lambda: 1_000_000)
    out = tmp_path / "run"
    assert main(["run", str(case_file), "--out", str(out)]) == 2
    line = one_line(capsys)
    assert "332 particles" in line and "need about 0.0017 GB" in line and "--ignore-memory-check" in line
    assert not out.exists()
    assert main(["run", str(case_file), "--out", str(out), "--ignore-memory-check"]) == 0


def test_the_memory_estimate_of_a_3d_run_is_its_own(tmp_path, capsys, monkeypatch):
    # catches: a 3-D run held to the 2-D bytes per particle (its neighbour lists and PPE rows hold
    # about 3.5 times as many pairs): 5116 particles x 11000 bytes = 56 MB against 50 MB available
    monkeypatch.setattr(runner, "available_memory", lambda: 50_000_000)
    out = tmp_path / "run"
    assert main(["run", "hydrostatic-3d", "--dx", "0.02", "--t-end", "0.002", "--out", str(out)]) == 2
    line = one_line(capsys)
    assert "5116 particles" in line and "need about 0.056 GB (11000 bytes per particle of a 3-D run" in line
    assert not out.exists()


def test_collapsing_dt_stops_with_the_criterion_and_what_to_try(case_file, tmp_path, capsys):
    # nu = 1e6 m2/s: the viscous limit 0.125 dx^2 / nu = 5e-11 s, 1e9 steps to t_end
    path = tmp_path / "viscous.toml"
    path.write_text(CASE.replace('method = "cmps-hs"', 'method = "cmps-hs"\nnu = 1e6'))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out)]) == 1
    line = one_line(capsys)
    assert "dt = 5e-11 s, limited by the viscous criterion" in line and "over the bound of 1e+07" in line
    assert "a smaller nu" in line and not out.exists()


def test_a_dt_collapsed_by_the_acceleration_limit_names_it(case_file, tmp_path, capsys):
    # the bug this catches: a time-step limit without its entry in DT_REMEDIES (a KeyError, not a
    # message); C_a = 1e-7 makes the second step's limit about 1e-10 s, over 1e7 steps to t_end
    out = tmp_path / "run"
    assert main(["run", str(case_file), "--out", str(out), "--option", "acceleration_number=1e-7"]) == 1
    line = one_line(capsys)
    assert "limited by the acceleration criterion" in line and "accelerating without bound" in line


def test_snapshots_record_their_output_time_and_snapshot_0_its_density(finished, tmp_path):
    particles, _ = ra.open_run(finished)
    assert particles["time"].dtype == "float64"  # seconds, not dates in 1970
    # output times that dt does not divide: the snapshots fall at the first step after them, steps 13,
    # 25, 38 and 50 of SMALL_DT (the same steps at the former 1 ms: 0.013, 0.025, 0.038, 0.05 s)
    path = tmp_path / "offbeat.toml"
    path.write_text(CASE.replace("output_interval = 0.01", "output_interval = 0.0125"))
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == 0
    offbeat, _ = ra.open_run(tmp_path / "run")
    exact = {"rel": 0, "abs": 1e-12}
    assert list(offbeat["output_time"].values) == pytest.approx([0.0, 0.0125, 0.025, 0.0375, 0.05], **exact)
    assert list(offbeat["time"].values) == pytest.approx([step * SMALL_DT for step in (0, 13, 25, 38, 50)], **exact)
    first = particles.isel(time=0)
    fluid = particles["kind"].values == 0
    # a still tank at t = 0: the interior sits on the lattice (n = n0 > 0), the top row is surface
    assert (first["n"].values[fluid] > 0).all() and first["free_surface"].values[fluid].any()
    assert not first["free_surface"].values[fluid].all()


@pytest.mark.parametrize("content", [b"", b"garbage" * 100, None])
def test_report_of_a_bad_vv_archive_is_one_line(tmp_path, content):
    path = tmp_path / "vv.nc"
    if content is None:  # a valid netCDF file without /convergence
        import netCDF4
        netCDF4.Dataset(path, "w").close()
    else:
        path.write_bytes(content)
    result = subprocess.run([sys.executable, "-m", "mpsval.cli", "report", str(tmp_path)], capture_output=True,
                            text=True, check=False)
    assert result.returncode == 1 and result.stderr.count("\n") == 1 and "Traceback" not in result.stderr, result.stderr
    assert "is not a readable V&V archive" in result.stderr, result.stderr  # not "unexpected ..."


def test_threads_beyond_the_cores_are_capped_with_a_warning(case_file, tmp_path):
    # the bug: --threads 100000 ended in a segmentation fault with nothing printed (the OpenMP thread
    # stacks), leaving a run directory that neither a rerun nor a resume accepted. In a process of
    # its own, so that a crash fails the test instead of the test runner
    out = tmp_path / "run"
    result = subprocess.run([sys.executable, "-m", "mpsval.cli", "run", str(case_file), "--out", str(out),
                             "--t-end", "0.005", "--threads", "100000"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "mpsval run: warning: --threads 100000 is more than the" in result.stderr
    assert ra.archive_counts(out)["snapshots"] >= 1


def test_a_reader_that_goes_away_ends_the_command_quietly():
    # the bug: `mpsval info RUN | head -1` printed "unexpected BrokenPipeError". The pipe is closed
    # before the command writes, so that its first line already finds no reader
    process = subprocess.Popen([sys.executable, "-m", "mpsval.cli", "cases"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    process.stdout.close()
    stderr = process.stderr.read()
    assert process.wait(timeout=60) == 141
    assert stderr == ""


class FakeClock:
    """Seconds of wall time that pass only when the test says so."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_progress_lines_come_every_interval_of_wall_time_with_the_time_left():
    # catches: a line per update instead of one per interval, a wrong wall time or time left
    clock, stream = FakeClock(), io.StringIO()
    meter = Progress("lines", every=10.0, stream=stream, clock=clock).meter("mpsval run", 1.0, 0.0)
    for second in range(1, 36):  # 40 s of wall time to t = 1 s: t = second / 40
        clock.now = float(second)
        meter.update(second / 40, "postfix", f"step {second}, t = {second / 40:g} / 1 s")
    meter.close()
    assert stream.getvalue().splitlines() == [
        "mpsval run: step 10, t = 0.25 / 1 s; 10 s wall so far, ETA 30 s",
        "mpsval run: step 20, t = 0.5 / 1 s; 20 s wall so far, ETA 20 s",
        "mpsval run: step 30, t = 0.75 / 1 s; 30 s wall so far, ETA 10 s"]
    quiet = io.StringIO()
    meter = Progress("quiet", stream=quiet, clock=clock).meter("mpsval run", 1.0, 0.0)
    clock.now += 100.0
    meter.update(1.0, "postfix", "the end")
    assert quiet.getvalue() == ""
    with pytest.raises(ValueError, match="progress mode 'loud' is none of bar, lines, quiet"):
        Progress("loud")


def test_the_bar_draws_on_a_terminal_that_reports_no_size():
    # the bug: on a terminal of 0 x 0 (a pseudo-terminal nobody sized) tqdm drew no bar at all
    main_side, terminal_side = pty.openpty()
    fcntl.ioctl(terminal_side, termios.TIOCSWINSZ, struct.pack("HHHH", 0, 0, 0, 0))
    with os.fdopen(main_side, "rb", buffering=0) as reader, os.fdopen(terminal_side, "w") as terminal:
        assert os.get_terminal_size(terminal.fileno()) == (0, 0)
        meter = Progress("bar", stream=terminal).meter("mpsval run", 1.0, 0.0)
        for tenth in range(1, 11):
            meter.update(tenth / 10, "dt=1e-03 s", "unused on a terminal")
        meter.close()
        drawn = b""
        while select.select([reader], [], [], 0)[0]:
            drawn += reader.read(65536)
    last = drawn.decode().replace("\r\n", "\n").split("\r")[-1].strip()
    assert last.startswith("100%|") and "dt=1e-03 s" in last and len(last) == 79, drawn  # 80 columns less one


def test_a_run_with_stderr_in_a_file_prints_progress_lines_and_none_with_quiet(case_file, tmp_path):
    # the bug: under `2> log` (nohup, CI, a batch job) a run printed nothing until its end. The
    # interval is far below a step's wall time, so that every one of the 10 steps gets its line; the
    # tenth step ends at 0.0100964 s, the first past --t-end 0.01 (0.01 s exactly at the former 1 ms)
    lines = {}
    for flags in ([], ["--quiet"]):
        log = tmp_path / f"stderr{len(flags)}"
        with open(log, "w") as stderr:
            result = subprocess.run([sys.executable, "-m", "mpsval.cli", "run", str(case_file), "--t-end", "0.01",
                                     "--out", str(tmp_path / f"run{len(flags)}"), "--progress-every", "1e-9", *flags],
                                    stdout=subprocess.PIPE, stderr=stderr, text=True, timeout=120)
        assert result.returncode == 0 and "10 steps to t = 0.0100964 s" in result.stdout, log.read_text()
        lines[len(flags)] = log.read_text().splitlines()
    pattern = re.compile(r"mpsval run: step (\d+), t = ([0-9.e-]+) / 0\.01 s, dt = 0\.00101 s; \d+ s wall so far, "
                         r"ETA (\d+ s|unknown)")
    matches = [pattern.fullmatch(line) for line in lines[0]]
    assert all(matches) and [int(m[1]) for m in matches] == list(range(1, 11)), lines[0]
    assert lines[1] == []
