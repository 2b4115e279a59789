"""The V&V report: index.html and report.md from a small synthetic
archive, rendered in a real headless browser (Debian's chromium, installed by `make test`)."""

import html.parser
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from mpsval.io.vv_archive import read_vv_archive, write_vv_archive
from mpsval.kernels.constants import KIND_DUMMY, KIND_FLUID, KIND_WALL
from mpsval.vv import gci, report
from mpsval.vv.metrics import SMOOTHING, smoothed
from mpsval.vv.report_document import MATRIX_COLOURS
from mpsval.vv.validation.spec import EQUAL, at_most, within

PRESETS = ("mps", "cmps", "cmps-hs")
#: the operators of the findings and the Laplacian: a few convergence plots keep the test quick
VERIFIED = ("gradient_cmps", "gradient_cmps_corrected", "viscous_sbv", "viscous_sbv_normalised", "number_density_rate",
            "number_density_rate_normalised", "laplacian")
FAILURE = "failed: pressure solve did not converge at step 12 (info 3)"
RHO_G_H = 1000.0 * 9.81 * 0.3
#: (metric, gated, simulated, reference, check) of the synthetic case per preset; cmps-hs failed
CASE_A = {
    "impact_time": (1, {"mps": (2.10, 2.12, 1), "cmps": (2.30, 2.12, 0)}),
    "plateau_mean": (1, {"mps": (0.70, math.nan, -2), "cmps": (0.71, math.nan, -2)}),
    "step_noise": (0, {"mps": (0.031, math.nan, -2), "cmps": (0.012, math.nan, -2)}),
    "hf_rms_rank": (1, {"mps": (2.0, 3.0, 0), "cmps": (1.0, 2.0, 0)}),
}
#: the targets of CASE_A's rows, whose bands the archive records
CASE_A_TARGETS = {"impact_time": within(0.02), "hf_rms_rank": EQUAL}


def energy_series(time: np.ndarray) -> dict:
    """A task archive's energy budget: a block falling with g for 0.2 s, then at rest on a wall that
    took its kinetic energy (scale E0 = 2 J m-1)."""
    falling = np.minimum(time, 0.2)
    kinetic = np.where(time <= 0.2, 0.5 * (9.81 * time) ** 2, 0.0)
    potential = -0.5 * 9.81**2 * falling**2
    work = kinetic + potential - 0.01 * time
    return {"kinetic_energy": ("time", kinetic, {"units": "J m-1"}), "potential_energy": ("time", potential),
            "wall_work": ("time", work), "energy_scale": ((), 2.0, {"units": "J m-1"})}


def task_archive(path: Path, case: str, preset: str, dx: float, status: str = "complete", energy: bool = True) -> Path:
    """A task archive of the layout the campaign writes: two gauges, two snapshots, and the energy
    budget unless it is one written before that was recorded."""
    time = np.linspace(0.0, 1.0, 101)
    gauges = ["sensor1", "sensor2"]
    pressure = RHO_G_H * np.stack([np.clip(np.sin(np.pi * time), 0, None), 0.5 * time], axis=1)
    kind = np.array([KIND_FLUID] * 120 + [KIND_WALL] * 30 + [KIND_DUMMY] * 10, dtype=np.int8)
    rng = np.random.default_rng(len(preset))
    x = rng.uniform(0, 1, (2, kind.size)).astype(np.float32)
    z = rng.uniform(0, 0.3, (2, kind.size)).astype(np.float32)
    active = np.ones((2, kind.size), dtype=np.int8)
    active[1, :5] = 0
    ds = xr.Dataset(
        {"pressure": (("time", "gauge"), pressure, {"units": "Pa"}),
         "pressure_nearest_wall": (("time", "gauge"), 1.1 * pressure, {"units": "Pa"}),
         "gauge_x": ("gauge", [1.0, 1.0]), "gauge_z": ("gauge", [0.01, 0.1]),
         "snapshot_x": (("snapshot", "particle"), x), "snapshot_z": (("snapshot", "particle"), z),
         "snapshot_p": (("snapshot", "particle"), (RHO_G_H * (0.3 - z) / 0.3).astype(np.float32)),
         "snapshot_active": (("snapshot", "particle"), active),
         "kind": ("particle", kind, {"flag_values": np.array([KIND_FLUID, KIND_WALL, KIND_DUMMY], dtype=np.int8),
                                     "flag_meanings": "fluid wall dummy"}),
         **(energy_series(time) if energy else {})},
        coords={"time": time, "gauge": gauges, "snapshot_time": ("snapshot", [0.2, 0.6]), "particle": np.arange(kind.size)},
        attrs={"case": case, "preset": preset, "dx": dx, "t_end": 1.0, "status": status, "wall_seconds": 3.0,
               "steps": time.size, "rho": 1000.0})
    path.parent.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(path)
    return path


def validation_group(case: str, rows: dict, resolutions=(0.02,), status=None, tasks=None, targets=None,
                     **attrs) -> xr.Dataset:
    """A /validation/<case> group as mpsval.vv.validation writes it, from ``rows``; with the
    acceptance bands of the metrics in ``targets`` (metric -> target), none without them (an
    archive written before the bands were recorded)."""
    metrics = list(rows)
    shape = (len(metrics), len(PRESETS), len(resolutions))
    simulated, reference = np.full(shape, np.nan), np.full(shape, np.nan)
    check = np.full(shape, -1, dtype=np.int8)
    gated = np.zeros(shape, dtype=np.int8)
    for k, (gate, values) in enumerate(rows.values()):
        gated[k] = gate
        for m, preset in enumerate(PRESETS):
            if preset in values:
                simulated[k, m, :], reference[k, m, :], check[k, m, :] = values[preset]
    status = np.array(status if status is not None else [["ok"] * len(resolutions)] * len(PRESETS))
    ds = xr.Dataset({
        "simulated": (("metric", "preset", "resolution"), simulated),
        "reference": (("metric", "preset", "resolution"), reference),
        "error": (("metric", "preset", "resolution"), simulated - reference),
        "check": (("metric", "preset", "resolution"), check),
        "gated": (("metric", "preset", "resolution"), gated),
        "rule": ("metric", [f"rule of {m}" for m in metrics]),
        "unit": ("metric", ["1"] * len(metrics)),
        "reference_source": ("metric", ["synthetic"] * len(metrics)),
        "wall_seconds": (("preset", "resolution"), np.full(shape[1:], 3.0)),
        "steps": (("preset", "resolution"), np.full(shape[1:], 101)),
        "status": (("preset", "resolution"), status),
    }, coords={"metric": metrics, "preset": list(PRESETS), "resolution": list(resolutions)},
        attrs={"case": case, "note": f"synthetic {case}", "t_end": 1.0, "profile": "test",
               "reference_status": "reference series present", **attrs})
    if tasks is not None:
        ds["task_archive"] = (("preset", "resolution"), np.array(tasks))
    if targets is not None:
        bands = np.full((2, *shape), np.nan)
        for k, metric in enumerate(metrics):
            for index in np.ndindex(shape[1:]):
                if metric in targets and np.isfinite(reference[(k, *index)]):
                    bands[(slice(None), k, *index)] = targets[metric].band(reference[(k, *index)])
        ds["band_low"], ds["band_high"] = (("metric", "preset", "resolution"), bands[0]), \
            (("metric", "preset", "resolution"), bands[1])
    return ds


def gci_group(case: str) -> xr.Dataset:
    per_preset = []
    for offset in (0.0, 0.1):
        results = {"impact_peak": gci.grid_convergence_index((0.005, 0.01, 0.02), (1.0 + offset, 1.1 + offset, 1.5)),
                   "plateau_mean": gci.grid_convergence_index((0.005, 0.01, 0.02), (0.7, 0.72, 0.68))}
        per_preset.append(gci.solution_verification_dataset(results, {"impact_peak": "1", "plateau_mean": "1"}, case))
    return xr.concat(per_preset, dim=xr.DataArray(["mps", "cmps"], dims="preset"), data_vars="all", coords="minimal",
                     compat="override")


def synthetic_vv_dir(out: Path, verification: Path, with_gci: bool = True) -> Path:
    """A V&V directory: the /convergence and /conservation of ``verification`` (a vv.nc), two
    synthetic validation cases with task archives (one run failed, one archive missing) and one
    without."""
    tree = read_vv_archive(verification)
    conv = tree["convergence"].to_dataset()
    conv = conv.sel(operator=list(VERIFIED), consistency_check=conv.check_operator.isin(list(VERIFIED)))
    tasks = [[f"runs/case-a/{p}.nc"] for p in PRESETS]
    for preset, (name,) in zip(PRESETS, tasks, strict=True):
        task_archive(out / name, "case-a", preset, 0.02, FAILURE if preset == "cmps-hs" else "complete")
    task_archive(out / "runs/case-b/mps.nc", "case-b", "mps", 0.02, energy=False)
    experiment = xr.Dataset({"exp1_x": ("exp1_sample", [0.2, 0.5, 0.8]), "exp1_y": ("exp1_sample", [0.4, 0.9, 0.5])})
    groups = {
        "convergence": conv,
        "conservation": tree["conservation"].to_dataset(),
        "validation/case-a": validation_group(
            "case-a", CASE_A, status=[["ok"], ["ok"], [FAILURE]], tasks=tasks, targets=CASE_A_TARGETS,
            history_gauges="sensor1 sensor2",
            pressure_scale=RHO_G_H, pressure_label="p/(rho g H)", time_scale=2.0, time_label="t sqrt(g/H)",
            overlay_sensor1="exp1"),
        "experiment/case-a": experiment,
        "validation/case-b": validation_group(
            "case-b", {"field_error": (1, {"mps": (0.004, 0.0, 1), "cmps": (0.003, 0.0, 1),
                                           "cmps-hs": (0.002, math.nan, -2)})},
            tasks=[["runs/case-b/mps.nc"], ["runs/case-b/gone.nc"], [""]]),
        # an archive written before the per-run task archives: no task_archive variable
        "validation/case-c": validation_group("case-c", {"peak": (0, dict.fromkeys(PRESETS, (1.0, math.nan, -2)))}),
    }
    if with_gci:
        groups["solution_verification/case-a"] = gci_group("case-a")
    write_vv_archive(out / "vv.nc", groups, "test", {"presets": list(PRESETS)})
    report.write_report(out / "vv.nc", out)
    return out


@pytest.fixture(scope="module")
def built(vv_run, tmp_path_factory):
    return synthetic_vv_dir(tmp_path_factory.mktemp("report"), vv_run / "vv.nc")


class _Tables(html.parser.HTMLParser):
    """Text and class of every cell of the table with a given id."""

    def __init__(self, element_id: str):
        super().__init__()
        self.element_id, self.inside, self.rows, self.cell = element_id, False, [], None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table" and attrs.get("id") == self.element_id:
            self.inside = True
        elif self.inside and tag == "tr":
            self.rows.append([])
        elif self.inside and tag in ("td", "th"):
            self.cell = [attrs.get("class", ""), ""]

    def handle_endtag(self, tag):
        if tag == "table":
            self.inside = False
        elif self.inside and tag in ("td", "th") and self.cell is not None:
            self.rows[-1].append(tuple(self.cell))
            self.cell = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell[1] += data


def html_matrix(page: str) -> list[list[tuple[str, str]]]:
    parser = _Tables(report.MATRIX_ID)
    parser.feed(page)
    return parser.rows


def markdown_matrix(text: str) -> list[list[str]]:
    lines = text.split("## Summary\n", 1)[1].splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("| preset"))
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        if not line.startswith("|---"):
            rows.append([cell.strip().replace("`", "") for cell in line.strip("|").split(" | ")])
    return rows


def test_matrix_rows_are_presets_and_cells_say_met_missed_no_reference_or_failed(built):
    rows = html_matrix((built / "index.html").read_text())
    assert [text for _, text in rows[0]] == ["preset", "operator order checks", "case-a", "case-b"]
    cells = {row[0][1]: row[1:] for row in rows[1:]}
    assert list(cells)[:len(PRESETS)] == list(PRESETS)  # then the presets that only the verification names
    for preset in list(cells)[len(PRESETS):]:
        assert cells[preset][1:] == [("", "not run")] * 2
    assert cells["mps"][1] == ("missed", "missed 1 of 3 (1 met, 1 no reference)")
    assert cells["cmps"][1] == ("missed", "missed 2 of 3 (1 no reference)")
    assert cells["cmps-hs"][1] == ("failed", f"run {FAILURE}")
    assert cells["mps"][2] == ("met", "met 1/1")
    assert cells["cmps-hs"][2] == ("noref", "no reference 1 of 1")
    assert all(status in ("met", "missed") for status, _ in (cells[p][0] for p in cells))


def test_each_case_starts_with_its_checks_one_by_one(built):
    parser = _Tables("matrix-case-a")
    parser.feed((built / "index.html").read_text())
    assert [text for _, text in parser.rows[0]] == ["preset", "impact_time", "plateau_mean", "hf_rms_rank"]
    cells = {row[0][1]: row[1:] for row in parser.rows[1:]}
    assert cells["mps"] == [("met", "met 2.1 (ref 2.12)"), ("noref", "no reference (0.7)"),
                            ("missed", "missed 2 (ref 3)")]
    assert cells["cmps"][0] == ("missed", "missed 2.3 (ref 2.12)")
    assert cells["cmps-hs"] == [("failed", f"run {FAILURE}")] * 3


def test_markdown_holds_the_same_matrix(built):
    from_html = [[text for _, text in row] for row in html_matrix((built / "index.html").read_text())]
    assert markdown_matrix((built / "report.md").read_text()) == from_html
    assert len(from_html) > 1 + len(PRESETS)


def test_every_section_is_written_with_its_figures(built):
    text = (built / "report.md").read_text()
    for heading in ("## Summary", "## Provenance", "### Runs", "## Findings on the printed formulas",
                    "## Operator verification", "## Momentum conservation", "## Validation against experiment",
                    "### case-a", "#### Pressure histories, dx = 0.02 m", "#### Snapshots, dx = 0.02 m",
                    "## Solution verification (GCI)", "## Pressure quality"):
        assert heading + "\n" in text, heading
    for name in ("history_case-a_dx0.02.png", "snapshots_case-a_dx0.02.png", "momentum.png",
                 "history_case-b_dx0.02.png"):
        assert (built / "plots" / name).stat().st_size > 10_000, name
        assert f"](plots/{name})" in text and f'src="plots/{name}"' in (built / "index.html").read_text()
    for equation in ("Eq. 14", "Eq. 18", "Eq. 25", "Eq. 26"):
        assert f"| {equation} |" in text


def case_sections(text: str) -> dict[str, str]:
    """The markdown of each case's section under "Validation against experiment"."""
    validation = text.split("## Validation against experiment\n", 1)[1].split("\n## ", 1)[0]
    return {part.split("\n", 1)[0]: part for part in ("\n" + validation).split("\n### ")[1:]}


def test_each_case_with_gated_rows_draws_them_against_dx(built):
    sections = case_sections((built / "report.md").read_text())
    page = (built / "index.html").read_text()
    for case in ("case-a", "case-b"):  # case-c has no gated row
        assert "#### Gated metrics against dx\n" in sections[case], case
        assert (built / "plots" / f"metrics_{case}.png").stat().st_size > 10_000
        assert f"](plots/metrics_{case}.png)" in sections[case] and f'src="plots/metrics_{case}.png"' in page
    assert "Gated metrics" not in sections["case-c"] and not (built / "plots" / "metrics_case-c.png").exists()
    assert "acceptance band" in sections["case-a"] and "records no acceptance bands" not in sections["case-a"]
    assert "This archive records no acceptance bands" in sections["case-b"]  # its group has none


def _band_extents(ax) -> list[tuple[float, float, float, float]]:
    """(x centre, x right / x left, lowest y, highest y) of every band drawn in ``ax``, in x order."""
    found = []
    for collection in ax.collections:
        if collection.get_label() == "acceptance band":
            x, y = collection.get_paths()[0].vertices.T
            found.append((float(np.sqrt(x.min() * x.max())), float(x.max() / x.min()), float(y.min()), float(y.max())))
    return sorted(found)


def test_a_gated_metric_against_dx_has_one_line_per_preset_and_the_band_of_each_gated_row():
    # catches: a preset without its line, a band from another row or not drawn, an unbounded side not
    # run to the panel's edge, a reference not drawn where the row is gated
    rows = {"impact_time": CASE_A["impact_time"], "noise": (1, dict.fromkeys(PRESETS, (0.004, 0.0, 1)))}
    ds = validation_group("case-a", rows, resolutions=(0.02, 0.01), targets={"impact_time": within(0.02),
                                                                            "noise": at_most(0.01)})
    ds["gated"].loc[{"metric": "noise", "preset": "cmps"}] = 0  # reported, not gated, for cmps
    figure = report.plots.gated_metrics_figure(ds, "case-a")
    impact, noise = figure.axes[:2]
    for ax in (impact, noise):
        assert [line.get_label() for line in ax.get_lines()] == list(PRESETS)
    np.testing.assert_array_equal(impact.get_lines()[0].get_ydata(), [2.10, 2.10])
    # impact_time: mps and cmps at each dx (cmps-hs has no value and no reference), all 2.12 +- 0.02
    bands = _band_extents(impact)
    assert len(bands) == 4
    np.testing.assert_allclose([b[1:] for b in bands], [(report.plots.SLOT, 2.10, 2.14)] * 4)  # each in its slot
    references = [c for c in impact.collections if c.get_label() == "reference"]
    assert len(references) == 4 and all(c.get_segments()[0][0][1] == pytest.approx(2.12) for c in references)
    # noise <= 0.01: from the panel's bottom, for the two gated presets at each dx
    bands = _band_extents(noise)
    assert len(bands) == 4
    np.testing.assert_allclose([b[2:] for b in bands], [(noise.get_ylim()[0], 0.01)] * 4)
    report.plots.plt.close(figure)


def test_the_pressure_history_has_a_panel_per_preset_and_gauge_raw_faint_and_smoothed_bold(tmp_path):
    tasks = {preset: xr.load_dataset(task_archive(tmp_path / f"{preset}.nc", "case-a", preset, 0.02))
             for preset in PRESETS}
    plotted = np.linspace(0.0, 2.0, 401)  # in the plotted units, t x 2
    overlay = (plotted, plotted**2)
    style = report.plots.HistoryStyle(["sensor1", "sensor2"], RHO_G_H, "p/(rho g H)", 2.0, "t sqrt(g/H)",
                                      {"sensor1": overlay})
    figure = report.plots.history_figure(tasks, style, "case-a")
    axes = np.array(figure.axes).reshape(len(PRESETS), 2)
    for m, preset in enumerate(PRESETS):
        task = tasks[preset]
        for g, gauge in enumerate(style.gauges):
            ax = axes[m, g]
            assert ax.get_title(loc="left") == f"{preset}, gauge {gauge}"
            raw, bold = ax.get_lines()[:2]
            p = task.pressure.sel(gauge=gauge).values / RHO_G_H
            np.testing.assert_array_equal(raw.get_ydata(), p)
            assert raw.get_alpha() == 0.3 and raw.get_linewidth() < bold.get_linewidth()
            t_mean, p_mean = smoothed(task.time.values, p, SMOOTHING)
            np.testing.assert_allclose(bold.get_xdata(), t_mean * 2.0)  # the case's time scale
            np.testing.assert_allclose(bold.get_ydata(), p_mean)
            experiment_lines = [line for line in ax.get_lines() if line.get_color() == "black"]
            assert len(experiment_lines) == (2 if gauge == "sensor1" else 0)  # raw and averaged
            if experiment_lines:  # averaged over the same 10 ms of simulated time: 20 ms of the plotted t
                np.testing.assert_allclose(experiment_lines[1].get_ydata(), smoothed(*overlay, SMOOTHING * 2.0)[1])
            assert ax.get_shared_x_axes().joined(ax, axes[0, 0]) and ax.get_shared_y_axes().joined(ax, axes[0, g])
    report.plots.plt.close(figure)


def test_the_energy_budget_of_the_runs_that_hold_one_is_drawn_and_the_others_said(built):
    text = (built / "report.md").read_text()
    case_a, case_b = text.split("### case-a\n")[1].split("### case-b\n")
    assert "#### Energy budget, dx = 0.02 m" in case_a and "over E0, the initial potential energy" in case_a
    assert (built / "plots" / "energy_case-a_dx0.02.png").stat().st_size > 10_000
    assert 'src="plots/energy_case-a_dx0.02.png"' in (built / "index.html").read_text()
    assert "#### Energy budget" not in case_b.split("### case-c")[0]
    assert "No energy budget at dx = 0.02 m for mps: the task archive holds none" in case_b


def test_the_energy_figure_draws_each_series_over_the_scale_and_their_balance():
    time = np.linspace(0.0, 1.0, 11)
    task = xr.Dataset(energy_series(time), coords={"time": time})
    series = report.plots.energy_budget(task)
    kinetic, potential, work = (task[name].values / 2.0 for name in ("kinetic_energy", "potential_energy", "wall_work"))
    np.testing.assert_array_equal(series["KE"], kinetic)
    np.testing.assert_array_equal(series["PE"], potential)
    np.testing.assert_array_equal(series["W (wall work)"], work)
    # the balance: what the wall took is no loss; the fluid's own 0.01 J m-1 s-1 is
    np.testing.assert_allclose(series["KE + PE - W"], 0.01 * time / 2.0, rtol=0.0, atol=1e-12)
    assert report.plots.has_energy_budget(task) and not report.plots.has_energy_budget(task.drop_vars("wall_work"))
    assert not report.plots.has_energy_budget(task.assign(energy_scale=0.0))


def test_findings_quote_the_measured_ratios(built):
    conv = read_vv_archive(built / "vv.nc")["convergence"].to_dataset()
    exact = float(conv.attrs["exact_ratio_tolerance"])
    lines = (built / "report.md").read_text().splitlines()

    def ratios(equation, form):
        row = next(line for line in lines if line.startswith(f"| {equation} |") and f"| {form} |" in line)
        return row.strip("|").split(" | ")[4:]

    dim, re = conv.space_dim.values[0], conv.re_over_l0.values[0]

    def measured(op):
        check = conv.consistency_check.values[list(conv.check_operator.values).index(op)]
        value = float(conv.consistency_ratio.sel(space_dim=dim, re_over_l0=re, consistency_check=check))
        return 0.0 if abs(value) <= exact else value

    assert float(ratios("Eq. 25", "as printed")[0]) == pytest.approx(measured("number_density_rate"), rel=1e-3)
    assert float(ratios("Eq. 26", "as printed")[0]) == pytest.approx(-measured("number_density_rate"), rel=1e-3)
    assert float(ratios("Eq. 14", "as printed")[0]) == 0.0
    assert float(ratios("Eq. 14", "variant")[0]) == pytest.approx(1.0)
    low, high = (float(v) for v in ratios("Eq. 18", "as printed")[0].split(" … "))
    assert low < high < 0  # printed as minus the kernel derivative; field-dependent


def test_failed_run_shows_its_error_and_its_record(built):
    text = (built / "report.md").read_text()
    assert f"| cmps-hs | 0.02 | 101 | 3.0 | {FAILURE} |" in text  # the runs table of the case
    assert f"run {FAILURE} (its record up to the failure is drawn)" in text
    assert FAILURE in (built / "index.html").read_text()


def test_missing_unreadable_and_absent_task_archives_are_text(built, tmp_path):
    text = (built / "report.md").read_text()
    assert "- cmps, dx = 0.02 m: task archive `runs/case-b/gone.nc` is missing" in text
    assert "- cmps-hs, dx = 0.02 m: no task archive" in text
    assert "### case-c\n" in text and "this V&V archive names no per-run task archives" in text
    copy = tmp_path / "copy"
    shutil.copytree(built, copy)
    (copy / "runs/case-a/cmps.nc").unlink()
    (copy / "runs/case-a/mps.nc").write_text("not netCDF")
    report.write_report(copy / "vv.nc", copy)
    text = (copy / "report.md").read_text()
    assert "- mps, dx = 0.02 m: task archive `runs/case-a/mps.nc` is unreadable" in text
    assert "- cmps, dx = 0.02 m: task archive `runs/case-a/cmps.nc` is missing" in text
    assert (copy / "plots/history_case-a_dx0.02.png").is_file()  # drawn from the failed run's record


def test_history_overlays_the_named_experiment_series(built):
    tree = read_vv_archive(built / "vv.nc")
    ds, experiment = tree["validation/case-a"].to_dataset(), tree["experiment/case-a"].to_dataset()
    task, why = report.read_task(built, ds, "mps", 0.02)
    assert why == ""
    style = report._history_style(ds, experiment, [task])
    assert style.gauges == ["sensor1", "sensor2"] and list(style.overlays) == ["sensor1"]
    np.testing.assert_array_equal(style.overlays["sensor1"][1], [0.4, 0.9, 0.5])
    assert (style.pressure_scale, style.time_scale) == (RHO_G_H, 2.0)


def test_gci_table_and_its_absence(built, vv_run, tmp_path):
    text = (built / "report.md").read_text()
    study = gci.grid_convergence_index((0.005, 0.01, 0.02), (1.0, 1.1, 1.5))
    assert study.convergence_class == "monotonic"
    row = next(line for line in text.splitlines() if line.startswith("| mps | `impact_peak` |"))
    cells = row.strip("|").split(" | ")
    assert cells[8] == "monotonic"
    assert float(cells[9]) == pytest.approx(study.observed_order, rel=1e-3)
    assert float(cells[12]) == pytest.approx(100 * study.gci_fine21, rel=1e-3)
    assert "| mps | `plateau_mean` |" in text and "| oscillatory |" in text
    bare = synthetic_vv_dir(tmp_path / "bare", vv_run / "vv.nc", with_gci=False)
    assert "Not computed in this campaign" in (bare / "report.md").read_text()


def test_pressure_quality_rows_of_each_preset(built):
    text = (built / "report.md").read_text().split("## Pressure quality\n", 1)[1]
    assert "| `step_noise` | 0.02 | 1 | 0.031 | 0.012 | run failed |" in text
    assert "| `hf_rms_rank` | 0.02 | 1 | 2 (expected 3) | 1 (expected 2) | run failed |" in text
    assert "field_error" not in text


def test_report_never_imports_the_method(built, tmp_path):
    code = (f"import sys\nfrom pathlib import Path\nfrom mpsval.vv import report\n"
            f"report.write_report(Path({str(built / 'vv.nc')!r}), Path({str(tmp_path)!r}))\n"
            "bad = sorted(m for m in sys.modules if m.startswith(('mpsval.method', 'mpsval.runner')))\n"
            "assert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], check=True)
    assert (tmp_path / "index.html").is_file()


# --- the browser ------------------------------------------------------------------------------------

def browser() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


WINDOW = (1400, 1000)


def screenshot(page: Path, out: Path) -> np.ndarray:
    """RGB (0-255) of ``page`` rendered by headless chromium in a WINDOW-sized viewport."""
    import matplotlib.image

    command = [browser(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
               "--force-device-scale-factor=1", f"--screenshot={out}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
               page.resolve().as_uri()]
    subprocess.run(command, check=True, capture_output=True, timeout=120)
    return np.rint(matplotlib.image.imread(out)[..., :3] * 255).astype(int)


def colour_pixels(image: np.ndarray, colour: str, tolerance: int = 3) -> int:
    rgb = np.array([int(colour[k:k + 2], 16) for k in (1, 3, 5)])
    return int((abs(image - rgb).max(axis=-1) <= tolerance).sum())


needs_browser = pytest.mark.skipif(browser() is None, reason="no chromium/chromium-browser on PATH (`make test` "
                                   "installs Debian's chromium)")


@needs_browser
def test_the_browser_shows_the_summary_matrix_in_the_first_screen(built, tmp_path):
    image = screenshot(built / "index.html", tmp_path / "page.png")
    assert image.shape[:2] == (WINDOW[1], WINDOW[0])
    assert image.std() > 20  # not blank
    # the matrix holds at least 2 met, 2 missed, 1 no-reference and 1 failed-run cell (a cell is at
    # least 7em by one line, some 3000 pixels); nothing else in the first screen has these backgrounds
    counts = {status: colour_pixels(image, colour) for status, colour in MATRIX_COLOURS.items()}
    cell = 1500
    assert counts["met"] > 2 * cell and counts["missed"] > 2 * cell, counts
    assert counts["noref"] > cell and counts["failed"] > cell, counts


@needs_browser
def test_the_matrix_test_fails_without_the_matrix(built, tmp_path):
    # the negative control of the test above: the page without its matrix table
    page = (built / "index.html").read_text()
    start = page.index(f'<table id="{report.MATRIX_ID}"')
    stripped = page[:start] + page[page.index("</table>", start) + len("</table>"):]
    (built / "no-matrix.html").write_text(stripped)
    image = screenshot(built / "no-matrix.html", tmp_path / "page.png")
    assert image.std() > 20
    assert all(colour_pixels(image, colour) < 200 for colour in MATRIX_COLOURS.values())


def test_the_snapshots_shown_are_those_nearest_the_key_instants_each_once():
    task = xr.Dataset({"snapshot_p": (("snapshot", "particle"), np.zeros((6, 2)))},
                      coords={"snapshot_time": ("snapshot", [0.0, 0.1, 0.2, 0.3, 0.4, 0.5])})
    chosen = report.key_snapshots(task, [0.33, 0.29, 0.04, 9.0])
    np.testing.assert_array_equal(chosen.snapshot_time.values, [0.0, 0.3, 0.5])  # nearest, once, in time order
    np.testing.assert_array_equal(report.key_snapshots(task, []).snapshot_time.values, [0.0, 0.2, 0.3, 0.5])


def test_the_oscillation_of_a_standing_wave_is_normalised_by_its_recorded_initial_values():
    # catches: A or E normalised by anything but the run's own A(0) and E0, or t over the fitted period
    columns = ("time", "mode_amplitude", "surface_projection", "kinetic_energy", "potential_change")
    rows = {"initial_amplitude": (0, dict.fromkeys(PRESETS, (0.02, 0.025, -1))),
            "initial_energy": (0, dict.fromkeys(PRESETS, (2.0, 1.5, -1))),
            "frequency": (0, dict.fromkeys(PRESETS, (6.0, 2 * math.pi, -1)))}
    ds = validation_group("standing-wave", rows, sample_columns=" ".join(columns))
    samples = np.array([[0.5, 0.01, 0.011, 0.3, -0.5], [1.0, -0.02, -0.019, 0.1, 0.2]])
    task = xr.Dataset({"sample": (("sample", "component"), samples)}, attrs={"status": "complete"})
    found = report._oscillations(ds, {"mps": task}, 0.02)
    assert list(found) == ["mps"]
    np.testing.assert_allclose(found["mps"].phase, [0.0, 0.5, 1.0])  # T = 1 s from the reference omega = 2 pi
    np.testing.assert_allclose(found["mps"].amplitude, [1.0, 0.5, -1.0])
    np.testing.assert_allclose(found["mps"].energy, [1.0, 0.9, 1.15])
    assert report._oscillations(validation_group("other", rows), {"mps": task}, 0.02) == {}
