"""`mpsval vv` and `mpsval report`."""

import shutil
import socket
import subprocess
import sys
from pathlib import Path

import dask
import pytest
from test_reliability import read_only_directory

from mpsval import cli
from mpsval.vv import campaign

BIN = Path(sys.executable).parent


def test_console_script_and_every_command_have_help():
    script = shutil.which("mpsval", path=str(BIN))
    assert script, "the console script mpsval is not installed in the environment"
    for args in ([], ["vv"], ["report"]):
        out = subprocess.run([script, *args, "--help"], capture_output=True, text=True, check=True)
        assert "usage: mpsval" in out.stdout


def test_vv_writes_archive_report_and_one_plot_per_operator(vv_run):
    import xarray as xr

    assert (vv_run / "vv.nc").is_file() and (vv_run / "index.html").is_file()
    summary = (vv_run / "report.md").read_text()
    with xr.open_dataset(vv_run / "vv.nc", group="convergence") as conv:
        operators = conv.operator.values
    for name in operators:
        assert (vv_run / "plots" / f"convergence_{name}.png").stat().st_size > 0
        assert f"`{name}`" in summary
    for heading in ("## Summary", "## Provenance", "## Findings on the printed formulas", "### Order checks",
                    "### Consistency ratios", "### Convergence", "## Momentum conservation"):
        assert heading in summary


def test_report_rebuilds_from_the_archive_alone(vv_run, tmp_path):
    copy = tmp_path / "vv"
    copy.mkdir()
    shutil.copy(vv_run / "vv.nc", copy)
    shutil.copytree(vv_run / "runs", copy / "runs")  # the runs' archives, which the report's figures read
    assert cli.main(["report", str(copy)]) == 0
    for name in ("report.md", "index.html"):
        assert (copy / name).read_text() == (vv_run / name).read_text()
    assert sorted(p.name for p in (copy / "plots").iterdir()) == sorted(p.name for p in (vv_run / "plots").iterdir())


def test_report_without_archive_fails_clearly(tmp_path, capsys):
    assert cli.main(["report", str(tmp_path)]) == 2  # a path that holds no archive: bad input
    assert "no V&V archive" in capsys.readouterr().err


def test_unknown_profile_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["vv", "--profile", "huge"])
    assert exit_info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_data_dir_defaults(monkeypatch, tmp_path):
    monkeypatch.setenv("MPSVAL_DATA", str(tmp_path))
    assert cli.default_data_dir() == tmp_path
    monkeypatch.delenv("MPSVAL_DATA")
    shared = cli.REPOSITORY.parent / "shared" / "data"
    assert cli.default_data_dir() == (shared if shared.is_dir() else None)


def test_missing_data_dir_is_refused(tmp_path, capsys):
    assert cli.main(["vv", "--data-dir", str(tmp_path / "absent"), "--out", str(tmp_path)]) == 2  # bad input
    assert "does not exist" in capsys.readouterr().err


@pytest.fixture
def nothing_starts(monkeypatch):
    """Fails the test if the campaign starts: its verification or a cluster for its runs."""
    def started(*args, **kwargs):
        raise AssertionError("the campaign started")
    monkeypatch.setattr(campaign.cv, "consistency", started)
    monkeypatch.setattr(campaign, "LocalCluster", started)


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unexpected" not in err[0], err
    return err[0]


def test_an_out_that_is_a_file_is_refused_before_anything_starts(tmp_path, capsys, nothing_starts):
    # the bug: about 55 runs started, each failing, before the campaign failed on the archive
    path = tmp_path / "a-file"
    path.write_text("the user's own")
    assert cli.main(["vv", "--out", str(path)]) == 2
    assert f"--out {path} exists and is not a directory" in one_error_line(capsys)
    assert path.read_text() == "the user's own"


def test_an_out_that_cannot_be_written_is_refused_before_anything_starts(tmp_path, capsys, nothing_starts):
    with read_only_directory(tmp_path / "read-only") as out:
        assert cli.main(["vv", "--out", str(out)]) == 2
        line = one_error_line(capsys)
        assert f"--out {out} cannot be written" in line and "choose another --out" in line
        assert list(out.iterdir()) == []


def test_an_unreachable_scheduler_is_refused_naming_it_before_anything_starts(tmp_path, capsys, nothing_starts):
    # the bug: "unexpected OSError" after Dask's connect timeout. Nothing listens on the port
    # (bound and closed again here); a 1 s connect timeout keeps the test short
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert cli.main(["vv", "--scheduler", address, "--out", str(tmp_path / "vv")]) == 2
    line = one_error_line(capsys)
    assert f"--scheduler {address}: cannot connect" in line and "dask scheduler" in line
    assert not (tmp_path / "vv" / campaign.ARCHIVE_NAME).exists() and not (tmp_path / "vv" / "runs").exists()


@pytest.mark.parametrize("flags, mode", [([], "lines"), (["--quiet"], "quiet")])
def test_vv_progress_goes_to_stderr_as_lines_and_quiet_silences_it(flags, mode, tmp_path, monkeypatch):
    # stderr is not a terminal here: lines (one per finished run, campaign.run_tasks), or none
    given = {}

    def run(profile, out, **kwargs):
        given["progress"] = kwargs["progress"]
        return out / campaign.ARCHIVE_NAME
    monkeypatch.setattr(campaign, "run", run)
    monkeypatch.setattr(campaign, "strict_failures", lambda tree: [])
    monkeypatch.setattr("mpsval.io.vv_archive.read_vv_archive", lambda path: None)
    assert cli.main(["vv", "--out", str(tmp_path), *flags]) == 0
    assert given["progress"].mode == mode and given["progress"].stream is None  # None: stderr
