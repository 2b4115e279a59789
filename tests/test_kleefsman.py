"""SPHERIC Test 2 (Kleefsman et al. 2005), 3-D: the case, its pressure gauges on the box's faces, the
water-level gauges (vertical lines) and their rule."""

import dataclasses
import tomllib

import numpy as np
import pytest
import xarray as xr

from mpsval.cases import LevelGauge, build
from mpsval.cases.builtin import builtin_case, builtin_path
from mpsval.cases.schema import CaseFileError, parse_case
from mpsval.io.vv_archive import write_vv_archive
from mpsval.kernels.constants import KIND_DUMMY, KIND_FLUID, KIND_WALL
from mpsval.method.probes import ProbeSet, water_levels
from mpsval.vv import campaign, reference_data, report, validation
from mpsval.vv import report_plots as plots
from mpsval.vv.tasks import RunRecord, Task
from mpsval.vv.validation import MET, MISSED, NO_REFERENCE, REPORTED
from mpsval.vv.validation.spec import connected_levels

CASE = "dam-break-kleefsman"
#: the wall + dummy layers of cmps-hs (re_lap = 4 l0)
LAYERS = 4


def test_the_case_builds_in_3d_with_its_counts_and_gauges():
    case = builtin_case(CASE)
    assert case.dim == 3 and case.tank.breadth == 1.0
    particles = build(case, case.dx, LAYERS)
    counts = {kind: int(np.count_nonzero(particles.kind == kind)) for kind in (KIND_FLUID, KIND_WALL, KIND_DUMMY)}
    # the column 1.228 x 1 x 0.55 m at dx = 0.05: 24 x 20 x 11 lattice sites
    assert counts == {KIND_FLUID: 5280, KIND_WALL: 5538, KIND_DUMMY: 17430}
    gauges = {g.name: g.position for g in case.gauges}
    assert list(gauges) == [f"P{k}" for k in range(1, 9)]
    box = case.walls[0]
    assert all(p[0] == box.x1 for name, p in gauges.items() if name in ("P1", "P2", "P3", "P4"))
    assert [gauges[f"P{k}"][2] for k in range(1, 5)] == [0.021, 0.061, 0.101, 0.141]
    assert [round(box.x1 - gauges[f"P{k}"][0], 4) for k in range(5, 9)] == [0.021, 0.061, 0.101, 0.141]
    assert all(gauges[f"P{k}"][2] == box.z1 for k in range(5, 9))


def test_face_gauges_read_the_face_and_the_fluid_before_it_not_the_box_interior():
    case, dx = builtin_case(CASE), 0.03
    particles = build(case, dx, LAYERS)
    probes = ProbeSet.create(case.gauges, particles.pos, particles.kind, dx)
    box = case.walls[0]
    nearest = particles.pos[probes.nearest_wall]
    # P1-P4: the nearest wall particle is on the front face's outermost column; P5-P8: on the top row
    np.testing.assert_allclose(nearest[:4, 0], box.x1 - 0.5 * dx, atol=0.5 * dx)
    np.testing.assert_allclose(nearest[4:, 2], box.z1 - 0.5 * dx, atol=0.5 * dx)
    # a pressure of 1 on the fluid and walls and 1e6 in the dummies: the readings are 1 though dummies are in reach
    p = np.where(particles.kind == KIND_DUMMY, 1.0e6, 1.0)
    distance = np.linalg.norm(particles.pos[None, :, :] - probes.points[:, None, :], axis=2)
    assert ((distance <= probes.radius[:, None]) & (particles.kind == KIND_DUMMY)).any()
    readings = probes.sample(particles.pos, p, particles.kind)
    np.testing.assert_array_equal(readings.pressure, 1.0)



# --- water-level gauges -------------------------------------------------------------------------------

def test_the_case_declares_h1_to_h4_on_the_centre_line():
    assert builtin_case(CASE).level_gauges == (
        LevelGauge("H1", (0.496, 0.5)), LevelGauge("H2", (0.992, 0.5)), LevelGauge("H3", (1.488, 0.5)),
        LevelGauge("H4", (2.638, 0.5)))


def test_water_level_is_the_highest_fluid_top_within_l0_of_the_line():
    l0 = 0.1
    column = np.array([[0.5, 0.5, (k + 0.5) * l0] for k in range(4)])       # a column four particles deep
    beside = np.array([[0.5 + 0.99 * l0, 0.5, 0.75], [0.5, 0.5 + 1.01 * l0, 2.0]])  # within l0; just beyond
    fluid = np.vstack([column, beside])
    lines = np.array([[0.5, 0.5], [0.5, 0.5 - 0.6 * l0], [2.0, 0.5]])
    # on the line: the particle within l0 beside it (top 0.8) is higher than the column's top 0.4; the one
    # 1.01 l0 away in y is not counted; 0.6 l0 off in y: the column alone (0.4); far away: dry, 0
    np.testing.assert_allclose(water_levels(lines, fluid, l0), [0.8, 0.4, 0.0])
    np.testing.assert_array_equal(water_levels(lines, np.zeros((0, 3)), l0), [0.0, 0.0, 0.0])
    # 2-D: lines at x, rows (x, z)
    np.testing.assert_allclose(water_levels(np.array([0.5, 0.7]), column[:, [0, 2]], l0), [0.4, 0.0])


def test_the_connected_level_is_the_top_of_the_column_standing_on_the_bed():
    l0 = 0.1
    column = np.array([[0.5, 0.5, (k + 0.5) * l0] for k in range(4)])            # on the bed, top 0.4
    # thrown up over it: a particle 2.5 l0 above the column's top particle (an empty height beyond 2 l0)
    splash = np.array([[0.5, 0.5, 0.35 + 2.5 * l0]])
    # at a second line, a blob 3 l0 above the bed with nothing under it, and at a third one a column whose
    # particles are 1.9 l0 apart (no empty layer: one column)
    floating = np.array([[1.5, 0.5, 0.3], [1.5, 0.5, 0.4]])
    sparse = np.array([[2.5, 0.5, 0.05 + 1.9 * l0 * k] for k in range(3)])
    fluid = np.vstack([column, splash, floating, sparse])
    lines = np.array([[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [3.5, 0.5]])
    np.testing.assert_allclose(connected_levels(lines, fluid, l0), [0.4, 0.0, 0.05 + 3.8 * l0 + 0.5 * l0, 0.0])
    # the highest-top rule reads the splash and the blob as level
    np.testing.assert_allclose(water_levels(lines, fluid, l0)[:2], [0.35 + 2.5 * l0 + 0.5 * l0, 0.45])
    # the bed where the case puts it; 2-D rows (x, z)
    np.testing.assert_allclose(connected_levels(lines[:1], fluid + [0.0, 0.0, 1.0], l0, bed=1.0), [1.4])
    np.testing.assert_allclose(connected_levels(np.array([0.5]), column[:, [0, 2]], l0), [0.4])


def _with_level_gauges(*tables, dim=3):
    if dim == 3:
        data = tomllib.loads(builtin_path(CASE).read_text())
    else:
        data = tomllib.loads(builtin_path("dam-break-lobovsky").read_text())
    return parse_case({**data, "level_gauge": list(tables)})


@pytest.mark.parametrize("tables,dim,message", [
    ([{"name": "H", "position": [0.5]}], 3, "level_gauge[0].position must be [x, y], the vertical line's horizontal "
                                            "position (the case is 3-D (dim = 3)), got [0.5]"),
    ([{"name": "H", "position": [0.5, 0.5]}], 2, "level_gauge[0].position must be [x], the vertical line's "
                                                 "horizontal position (the case is 2-D (dim = 2))"),
    ([{"name": "H", "position": [3.5, 0.5]}], 3, "level_gauge 'H' at (x, y) = (3.5, 0.5) lies outside the tank "
                                                 "[0, 3.22] x [0, 1] m"),
    ([{"name": "H", "position": [0.5, -0.1]}], 3, "lies outside the tank"),
    ([{"name": "H", "position": [0.5, 0.5]}, {"name": "H", "position": [1.0, 0.5]}], 3,
     "level_gauge names must be unique, got H, H"),
    ([{"name": "H", "position": [0.5, "a"]}], 3, "level_gauge[0].position[1] must be a number"),
    ([{"position": [0.5, 0.5]}], 3, "level_gauge[0].name is required"),
    ([{"name": "H", "position": [0.5, 0.5], "rule": "mean"}], 3, "level_gauge[0].rule = 'mean'; allowed: "
                                                                 "highest-fluid-top"),
])
def test_a_bad_level_gauge_is_refused_naming_the_field(tables, dim, message):
    with pytest.raises(CaseFileError) as error:
        _with_level_gauges(*tables, dim=dim)
    assert message in str(error.value) and "\n" not in str(error.value)


# --- the reference series -------------------------------------------------------------------------------

SPHERIC_HEADER = ("#Time (s),P1 (Pa),P2 (Pa),P3 (Pa),P4 (Pa),P5 (Pa),P6 (Pa),P7 (Pa),P8 (Pa),,H1 (m),H2 (m),H3 (m),"
                  "H4 (m)\n")


def _spheric_file(tmp_path, header=SPHERIC_HEADER, rows=None):
    """A SPHERIC-format file in a data directory: quoted fields with decimal commas."""
    rows = rows if rows is not None else [
        ['"0,001"'] + [f'"{k},5"' for k in range(1, 9)] + ["", '"0,01"', '"0,02"', '"0,03"', '"0,55"'],
        ['"0,002"'] + [f'"-{k}"' for k in range(1, 9)] + ["", '"0,11"', '"0,12"', '"0,13"', '"0,54"']]
    folder = tmp_path / reference_data.KLEEFSMAN
    folder.mkdir(exist_ok=True)
    (folder / reference_data.KLEEFSMAN_FILE).write_text(header + "".join(",".join(r) + "\n" for r in rows))
    return tmp_path


def test_kleefsman_loaders_read_decimal_commas_and_swap_h1_h3_back(tmp_path):
    directory = _spheric_file(tmp_path)
    pressure = reference_data.kleefsman_pressure(directory)
    assert list(pressure) == [f"P{k}" for k in range(1, 9)]
    np.testing.assert_array_equal(pressure["P3"].x, [0.001, 0.002])
    np.testing.assert_array_equal(pressure["P3"].y, [3.5, -3.0])
    assert pressure["P3"].units == ("s", "Pa") and pressure["P3"].meta["citation"].startswith("Kleefsman")
    levels = reference_data.kleefsman_water_levels(directory)
    # the file's H1 column is the gauge H3's and the other way round; H2 and H4 as labelled
    np.testing.assert_array_equal(levels["H1"].y, [0.03, 0.13])
    np.testing.assert_array_equal(levels["H3"].y, [0.01, 0.11])
    np.testing.assert_array_equal(levels["H2"].y, [0.02, 0.12])
    np.testing.assert_array_equal(levels["H4"].y, [0.55, 0.54])


def test_kleefsman_loaders_name_the_missing_file_column_or_field(tmp_path):
    with pytest.raises(FileNotFoundError, match=reference_data.KLEEFSMAN_FILE):
        reference_data.kleefsman_pressure(tmp_path)
    _spheric_file(tmp_path, header=SPHERIC_HEADER.replace("P3 (Pa)", "P3 (kPa)"))
    with pytest.raises(reference_data.ReferenceDataError, match=r"no column 'P3 \(Pa\)'"):
        reference_data.kleefsman_pressure(tmp_path)
    assert set(reference_data.kleefsman_water_levels(tmp_path)) == {"H1", "H2", "H3", "H4"}
    _spheric_file(tmp_path, rows=[['"0,001"'] + ['"x"'] * 8 + ["", '"0"', '"0"', '"0"', '"0,55"']])
    with pytest.raises(reference_data.ReferenceDataError, match=r"experimental_data.csv:2: not 13 numbers"):
        reference_data.kleefsman_pressure(tmp_path)


def test_kleefsman_series_match_tnl_sphs_resave_and_share_the_release_as_origin():
    directory = reference_data.data_dir()
    if directory is None or not (directory / reference_data.KLEEFSMAN).is_dir():
        pytest.skip("no SPHERIC Test 2 data: set MPSVAL_DATA or provide ../shared/data/spheric_test2_kleefsman")
    pressure = reference_data.kleefsman_pressure(directory)
    levels = reference_data.kleefsman_water_levels(directory)
    assert len(pressure["P1"].x) == 7395
    resaved = np.loadtxt(directory / reference_data.KLEEFSMAN / "water_level.dat")
    for k, gauge in enumerate(reference_data.KLEEFSMAN_LEVEL_GAUGES, start=1):
        np.testing.assert_allclose(levels[gauge].y, resaved[:, k], rtol=1e-9)
    np.testing.assert_allclose(pressure["P5"].y, np.loadtxt(directory / reference_data.KLEEFSMAN / "pressure.dat")[:, 5])
    origin = reference_data.kleefsman_time_origin(directory)
    # the front wets the gauges in the order it reaches them: H3 (1.488 m), H2 (0.992 m), the box, H1 (0.496 m)
    assert origin["wet_H3"] < origin["wet_H2"] < origin["impact_P1"] < origin["wet_H1"]
    assert origin["impact_P1"] == pytest.approx(0.394, abs=0.001)
    assert max(origin["speed_gate_H3"], origin["speed_H3_H2"], origin["speed_H2_box"]) < origin["ritter_bound"]
    assert origin["wet_H3"] > origin["earliest_wet_H3"]
    assert origin["H4_at_t0"] == pytest.approx(origin["column_height"], rel=0.01)


# --- the rows -------------------------------------------------------------------------------------------

def _series(name, x, y, unit):
    return reference_data.ReferenceSeries(name, {}, ("t", name), ("s", unit), x, y)


def _record(p1_onset, p1_level, h2_offset, spike=0.0, samples_every=0.001):
    """A synthetic run: P1 and P3 step from 0 to ``p1_level`` Pa at ``p1_onset`` s, with ``spike`` Pa more
    at the one step at 1 s; the levels at H1-H4 those of the synthetic experiment below plus ``h2_offset``
    m at H2."""
    t = np.arange(0.0, 2.0, 0.0005)
    pressure = np.where(t >= p1_onset, p1_level, 0.0) + np.where(np.isclose(t, 1.0), spike, 0.0)
    ts = np.arange(0.0005, 2.0, samples_every)
    levels = [np.where(ts >= 0.9, 0.2, 0.0), 0.1 + h2_offset + 0 * ts, np.where(ts >= 0.2, 0.1, 0.0), 0.5 - 0.1 * ts]
    gauges = tuple(f"P{k}" for k in range(1, 9))
    return RunRecord(builtin_case(CASE), "cmps-hs", 0.02, "complete", 1.0, t, gauges,
                     np.repeat(pressure[:, None], 8, axis=1), np.zeros((t.size, 8)), np.zeros(8),
                     np.column_stack([ts, *levels]), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool))


def _references():
    t = np.arange(0.0, 7.0, 0.001)
    step = np.where(t >= 0.4, 8000.0, 0.0)
    levels = {"H1": np.where(t >= 0.9, 0.2, 0.0), "H2": 0.1 + 0 * t, "H3": np.where(t >= 0.2, 0.1, 0.0),
              "H4": 0.5 - 0.1 * t}
    return {"pressure": {f"P{k}": _series(f"P{k}", t, step, "Pa") for k in range(1, 9)},
            "levels": {g: _series(g, t, h, "m") for g, h in levels.items()}}


def _checks(record):
    spec = validation.SPECS[CASE]
    return {row.metric: (row.simulated, row.reference, validation.check_of(spec.rules[row.metric], row.simulated,
                                                                        row.reference), row.gated)
            for row in spec.rows(record, _references(), "cmps-hs", "test")}


def test_kleefsman_rows_meet_their_targets_on_a_run_within_them():
    rows = _checks(_record(p1_onset=0.4075, p1_level=9500.0, h2_offset=0.054, spike=4000.0))
    assert set(rows) == set(validation.SPECS[CASE].rules)
    # the impact 7.5 ms late (2 % of 0.4 s is 8 ms): met; the plateau 18.75 % high and the one-step spike 200 Pa
    # over 10 ms: the smoothed peak 21 % high (25 %) met, where the raw one would miss; the mean (15 %) missed;
    # the level 54 mm off at H2 (bound 55 mm): met
    assert rows["P1_impact_instant"][:2] == pytest.approx((0.4075, 0.4)) and rows["P1_impact_instant"][2] == MET
    assert rows["P1_smoothed_peak"][:2] == pytest.approx((9700.0, 8000.0)) and rows["P1_smoothed_peak"][2] == MET
    assert rows["P1_mean_after_impact"][2] == MISSED
    assert rows["H2_level_rms_error"][0] == pytest.approx(0.054) and rows["H2_level_rms_error"][2] == MET
    assert rows["H4_level_rms_error"][0] == pytest.approx(0.0, abs=1e-9) and rows["H4_level_rms_error"][2] == MET
    assert rows["H1_wet_instant"][:2] == pytest.approx((0.9005, 0.9), abs=1e-6)
    assert rows["H3_wet_instant"][:2] == pytest.approx((0.2005, 0.2), abs=1e-6)
    gated = {metric for metric, row in rows.items() if row[3]}
    assert gated == {"P1_impact_instant", "P1_smoothed_peak", "P1_mean_after_impact", "H2_level_rms_error",
                     "H4_level_rms_error"}
    assert {rows[m][2] for m in rows if not rows[m][3]} == {REPORTED}


def test_kleefsman_rows_miss_outside_their_targets():
    rows = _checks(_record(p1_onset=0.4085, p1_level=9000.0, h2_offset=0.056))
    # 8.5 ms late (> 2 %), the peak 12.5 % high (met), the mean 12.5 % high (met), the level 56 mm off
    assert rows["P1_impact_instant"][2] == MISSED
    assert rows["P1_smoothed_peak"][2] == MET and rows["P1_mean_after_impact"][2] == MET
    assert rows["P1_mean_after_impact"][:2] == pytest.approx((9000.0, 8000.0))
    assert rows["H2_level_rms_error"][2] == MISSED
    assert _checks(_record(0.4, 10100.0, 0.0))["P1_smoothed_peak"][2] == MISSED  # 26 % high


def test_the_connected_level_rows_read_the_snapshots_and_leave_out_water_thrown_above(tmp_path):
    # a run's snapshots every 20 ms: at each gauge a column of particles (dx = 0.02) up to the synthetic
    # experiment's level, and at H2 a particle 0.3 m above its column; the samples of the gated rule are
    # the experiment's plus 0.3 m at H2, as the highest-top rule would read them
    record = _record(p1_onset=0.4, p1_level=8000.0, h2_offset=0.3)
    dx, times = record.dx, np.arange(0.0, 2.0001, 0.02)
    lines = np.array([g.position for g in record.case.level_gauges])
    experiment = _references()["levels"]
    snapshots = []
    for time in times:
        columns = [np.column_stack([np.tile(line, (n, 1)), (np.arange(n) + 0.5) * dx])
                   for line, n in ((line, int(np.interp(time, experiment[g].x, experiment[g].y) / dx + 1e-9))
                                   for line, g in zip(lines, ("H1", "H2", "H3", "H4"), strict=True))]
        snapshots.append(np.vstack([*columns, [[*lines[1], 0.1 + 0.3 - dx / 2]]]))
    width = max(len(s) for s in snapshots)
    padded = np.zeros((len(times), width, 3))
    active = np.zeros((len(times), width), dtype=np.int8)
    for k, pos in enumerate(snapshots):
        padded[k, :len(pos)], active[k, :len(pos)] = pos, 1
    archive = tmp_path / "run.nc"
    xr.Dataset({f"snapshot_{a}": (("snapshot", "particle"), padded[:, :, i]) for i, a in enumerate("xyz")}
               | {"snapshot_active": (("snapshot", "particle"), active),
                  "kind": ("particle", np.full(width, KIND_FLUID, dtype=np.int8))},
               coords={"snapshot_time": ("snapshot", times)}).to_netcdf(archive)
    rows = _checks(dataclasses.replace(record, archive=archive))
    assert rows["H2_level_rms_error"][0] == pytest.approx(0.3) and rows["H2_level_rms_error"][2] == MISSED
    assert rows["H2_level_rms_error_connected"][0] == pytest.approx(0.0, abs=1e-9)
    # the columns are whole particles: H4 (0.5 - 0.1 t) within one dx, the steps of H1 and H3 read 20 ms late
    assert 0.0 < rows["H4_level_rms_error_connected"][0] <= dx
    assert rows["H2_level_rms_error_connected"][2] == REPORTED and not rows["H2_level_rms_error_connected"][3]
    # without an archive the rows have no value
    assert np.isnan(_checks(record)["H2_level_rms_error_connected"][0])


def test_kleefsman_runs_a_few_steps_into_its_groups(tmp_path):
    runs = validation.CaseRuns((0.05,), 2.0, max_steps=3)
    groups = validation.run_case(CASE, runs, ("cmps-hs",), "test", reference_data.data_dir(), tmp_path,
                                 log=lambda line: None)
    ds = groups[f"validation/{CASE}"]
    assert ds.status.item() == "complete" and int(ds.steps.item()) == 3
    assert ds.attrs["level_gauges"] == "H1 H2 H3 H4" and ds.attrs["snapshot_slice_y"] == 0.5
    task = RunRecord.read(tmp_path / ds.task_archive.item())
    # a sample (t, H1..H4) at the first step (every 1 ms): H4 in the reservoir reads the column's top, the rest dry
    assert task.samples.shape == (3, 5)
    np.testing.assert_allclose(task.samples[0, 1:], [0.0, 0.0, 0.0, 0.55], atol=1e-4)
    if groups[f"experiment/{CASE}"].attrs["status"] == "no reference series":
        assert (ds.check.values == NO_REFERENCE).all()
    else:  # three steps reach no impact: a gated row without a simulated value is missed, never met
        assert ds.check.sel(metric="P1_impact_instant").item() == MISSED
    # the report draws the levels and the snapshots as a slab of the box's centre plane
    report.write_report(write_vv_archive(tmp_path / "vv.nc", groups, "test", {}), tmp_path)
    assert (tmp_path / "plots" / "levels_dam-break-kleefsman_dx0.05.png").is_file()
    text = (tmp_path / report.MARKDOWN_NAME).read_text()
    assert "the level at the gauges H1, H2, H3, H4" in text
    assert "in the x-z plane, the slab of particles within dx of y = 0.5 m" in text


def test_a_3d_snapshot_panel_draws_the_slab_within_dx_of_its_y():
    y = np.array([[0.5, 0.5 + 0.9 * 0.02, 0.5 - 1.1 * 0.02, 0.9]])
    task = xr.Dataset({"snapshot_x": (("snapshot", "particle"), np.zeros_like(y)),
                       "snapshot_y": (("snapshot", "particle"), y)}, attrs={"dx": 0.02})
    np.testing.assert_array_equal(plots.in_view(task, 0.5), [[True, True, False, False]])
    assert plots.in_view(task, None).all() and plots.in_view(task.drop_vars("snapshot_y"), 0.5).all()


# --- the campaign ---------------------------------------------------------------------------------------

def test_the_full_profile_runs_kleefsman_for_two_presets_and_the_quick_one_not_at_all():
    full, quick = campaign.PROFILES["full"], campaign.PROFILES["quick"]
    runs = full.validation[CASE]
    assert runs.t_end == 2.0 and len(runs.resolutions) == 1
    assert runs.presets_of(full.presets) == ("cmps-hs", "cmps-hs-hl-wc-asym-vp-shift")
    assert CASE not in quick.validation
    # a case without a preset list runs every preset of the profile, in its order
    assert full.validation["dam-break-lobovsky"].presets_of(full.presets) == full.presets
    tasks = validation.tasks_of(CASE, runs, runs.presets_of(full.presets))
    assert [t.preset for t in tasks] == ["cmps-hs", "cmps-hs-hl-wc-asym-vp-shift"]


def test_a_3d_run_costs_t_end_over_dx_to_the_fourth_in_the_campaign_s_order():
    # particles ~ dx^-dim and steps ~ dx^-1 (per unit of fluid volume)
    assert campaign._cost(Task(CASE, "cmps-hs", 0.03, 2.0)) == pytest.approx(2.0 / 0.03 ** 4)
    assert campaign._cost(Task("dam-break-lobovsky", "cmps-hs", 0.005, 1.2)) == pytest.approx(1.2 / 0.005 ** 3)
