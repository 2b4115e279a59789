"""The flip-through case (after Hattori et al. 1994): the designed flume builds (P3 at the
still-water level, 0.125 m of still water at the wall, the wavemaker moving), runs a few steps into
its validation group, and its rows are right on synthetic wall-pressure series with a planted peak."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from mpsval.cases import build
from mpsval.cases.builtin import builtin_case, builtin_folder
from mpsval.kernels.constants import KIND_FLUID
from mpsval.vv import validation
from mpsval.vv.validation import FT_C_S, FT_DEPTH, FT_GAUGES, FT_H_F, FT_P3, FT_SWL

pytestmark = pytest.mark.validation

NAME = "flip-through-hattori"
RHO = 1000.0
RHO_G_HF = RHO * validation.GRAVITY * FT_H_F


def rows_by_name(rows):
    return {row.metric: row for row in rows}


# --- the case ---------------------------------------------------------------------------------------

def wall_x(case):
    return next(g.position[0] for g in case.gauges if g.name == FT_P3)


def test_case_has_p3_at_still_water_level_with_the_seed_depth_at_the_wall():
    case = builtin_case(NAME)
    assert (builtin_folder(NAME) / "README.md").is_file()
    gauges = {g.name: g.position for g in case.gauges}
    assert tuple(gauges) == FT_GAUGES
    assert gauges[FT_P3][1] == FT_SWL
    heights = [gauges[g][1] for g in FT_GAUGES]
    assert heights == sorted(heights) and np.allclose(np.diff(heights), 0.02)
    x = wall_x(case)
    assert all(position[0] == x for position in gauges.values()) and x == case.tank.width
    # along a vertical line just off the wall: bed (top of the solids) and still-water level (top of the fluid)
    z = np.linspace(0.0, 0.5, 500001)
    near = np.full(z.shape, x - 1e-6)
    solid = np.any([wall.contains(near, z) for wall in case.walls], axis=0)
    fluid = np.any([shape.contains(near, z) for shape in case.fluid], axis=0)
    bed = z[solid].max() if solid.any() else 0.0  # no block at the wall: the tank's floor, z = 0
    surface = z[fluid].max()
    assert surface == pytest.approx(FT_SWL, abs=2e-6)
    assert surface - bed == pytest.approx(FT_DEPTH, abs=2e-6)


def test_wavemaker_block_pulls_back_then_pushes_past_its_rest_position_and_stops():
    case = builtin_case(NAME)
    moving = [k for k in range(len(case.walls)) if case.motion_of(k) is not None]
    assert len(moving) == 1
    motion = case.motion_of(moving[0])
    t = np.linspace(0.0, motion.time[-1], 251)
    strokes = np.array([motion.kinematics(v)[0][0] for v in t])
    back = int(np.argmin(strokes))
    # the README's stroke: back 0.13 m by t = 0.6 s (the trough), then 0.26 m forward (the crest)
    assert t[back] == pytest.approx(0.6, abs=0.01) and strokes[back] == pytest.approx(-0.13, abs=1e-4)
    assert np.all(np.diff(strokes[: back + 1]) <= 1e-9) and np.all(np.diff(strokes[back:]) >= -1e-9)
    d_end = motion.kinematics(motion.time[-1] + 1.0)[0]
    assert d_end[0] == pytest.approx(0.13, abs=1e-6) and d_end[1] == 0.0
    particles = build(case, 0.02, 3)
    assert np.count_nonzero(particles.moving_block == moving[0]) > 0
    assert np.count_nonzero(particles.kind == KIND_FLUID) > 0


def test_case_runs_a_few_steps_into_its_group_nan_safe(tmp_path):
    groups = validation.run_case(NAME, validation.CaseRuns((0.025,), 2.0, max_steps=4), ("cmps-hs",), "test",
                                 None, tmp_path, log=lambda line: None)
    ds = groups[f"validation/{NAME}"]
    assert ds.status.item() == "complete" and int(ds.steps.item()) == 4
    assert list(ds.metric.values) == list(validation.SPECS[NAME].rules)
    noise = ds.simulated.sel(metric=["P3_step_noise", "P3_hf_rms"]).values
    assert np.isnan(noise).all()  # the 4-step record does not cover the window after the peak
    assert groups[f"experiment/{NAME}"].hattori_flip_through_y.values.tolist() == [200.0]
    assert int(ds.gated.sel(metric="max_pressure_elevation").item()) == 1


# --- the rows on synthetic series --------------------------------------------------------------------

def planted(z_gauges, peak_gauge: int, t_peak: float = 0.3, rise: float = 0.01, p3_peak: float = 3.0,
            largest: float = 5.0, dt: float = 1e-5, t_end: float = 0.6):
    """Wall pressures (Pa) with a triangle at P3 rising linearly from 0 to ``p3_peak`` p* over
    ``rise`` s before ``t_peak``, and the largest value (``largest`` p*) at gauge ``peak_gauge``
    2 ms later (P3 at 4/5 of its peak then); the per-step samples of the case's measure: a surface
    top in the crest strip peaking 0.069 m above SWL before the peaks and twice that after them, the
    water level at the wall falling to 0.3 H_F below SWL 0.05 s before the peak (lower still after
    it), and an air pocket of 0.1 H_F^2 0.06 s before the peak, 0.02 H_F^2 0.03 s before it and 1 H_F^2
    after it (only the second lies in the 50 ms before the peak)."""
    t = np.arange(0.0, t_end + 0.5 * dt, dt)
    p_star = np.zeros((t.size, len(FT_GAUGES)))
    p3 = FT_GAUGES.index(FT_P3)
    p_star[:, p3] = p3_peak * np.clip(1.0 - np.abs(t - t_peak) / rise, 0.0, None)
    k = int(np.argmin(abs(t - (t_peak + 0.2 * rise))))
    p_star[k, peak_gauge] = largest
    wave_t = t[::100]
    after = wave_t >= t_peak + 0.2 * rise + 0.001
    crest = FT_SWL + FT_H_F * np.exp(-((wave_t - (t_peak - 0.05)) / 0.02) ** 2)
    crest[after] = FT_SWL + 2.0 * FT_H_F  # after the peak: not the incident crest
    wall_level = FT_SWL - 0.3 * FT_H_F * np.exp(-((wave_t - (t_peak - 0.05)) / 0.02) ** 2)
    wall_level[after] = FT_SWL - FT_H_F
    air = np.zeros(wave_t.size)
    air[np.argmin(abs(wave_t - (t_peak - 0.06)))] = 0.1 * FT_H_F ** 2
    air[np.argmin(abs(wave_t - (t_peak - 0.03)))] = 0.02 * FT_H_F ** 2
    air[after] = FT_H_F ** 2
    samples = np.stack([wave_t, crest, wall_level, air], axis=1)
    return validation.flip_through_rows(t, p_star * RHO_G_HF, z_gauges, samples, RHO)


GAUGE_Z = [FT_SWL + 0.02 * (n - FT_GAUGES.index(FT_P3)) for n in range(len(FT_GAUGES))]


def test_rows_of_a_planted_peak():
    rows = rows_by_name(planted(GAUGE_Z, peak_gauge=3))           # P4, 0.02 m above SWL
    scale = FT_C_S / FT_H_F
    assert rows["P3_peak_magnitude"].simulated == pytest.approx(3.0, rel=1e-12)
    assert rows["P3_peak_instant"].simulated == pytest.approx(0.3 * scale, rel=1e-9)
    # the origin: first p* > 0.5 on the rise, 0.5/3 of the 0.01 s ramp after its start
    assert rows["P3_rise_time"].simulated == pytest.approx((0.01 - 0.01 * 0.5 / 3.0) * scale, abs=1e-5 * scale)
    assert rows["P3_rise_time"].reference == 200.0
    profile = [rows[f"{g}_profile_at_peak"].simulated for g in FT_GAUGES]
    np.testing.assert_allclose(profile, [0.0, 0.0, 2.4, 5.0, 0.0, 0.0], atol=1e-9)
    assert rows["max_pressure_elevation"].simulated == pytest.approx(0.02 / FT_H_F)
    assert rows["max_pressure_elevation"].gated
    assert rows["crest_elevation"].simulated == pytest.approx(1.0, abs=1e-3)
    assert rows["trough_at_wall"].simulated == pytest.approx(-0.3, abs=1e-3)
    assert rows["wave_height_at_wall"].simulated == pytest.approx(1.3, abs=2e-3)
    assert rows["wave_height_at_wall"].reference == 1.0
    assert rows["air_pocket_area"].simulated == pytest.approx(0.02, rel=1e-12)
    assert math.isnan(rows["P3_step_noise"].simulated)  # zero mean after the triangle: NaN, not an error
    assert rows["P3_hf_rms"].simulated == 0.0


@pytest.mark.parametrize("offset, check", [(0.0344, validation.MET), (0.0346, validation.MISSED),
                                           (-0.0344, validation.MET), (-0.0346, validation.MISSED)])
def test_gated_elevation_check_on_either_side_of_half_the_wave_height(offset, check):
    z = list(GAUGE_Z)
    z[4] = FT_SWL + offset
    row = rows_by_name(planted(z, peak_gauge=4))["max_pressure_elevation"]
    assert row.simulated == pytest.approx(offset / FT_H_F)
    rule = validation.SPECS[NAME].rules["max_pressure_elevation"]
    assert validation.check_of(rule, row.simulated, row.reference) == check


def test_noise_after_the_peak_and_nan_on_short_records():
    t = np.arange(0.0, 0.6, 1e-3)
    rng = np.random.default_rng(3)
    p_star = np.zeros((t.size, len(FT_GAUGES)))
    p3 = FT_GAUGES.index(FT_P3)
    p_star[:, p3] = 1.0 + 0.01 * rng.standard_normal(t.size)
    p_star[100, p3] = 4.0                                         # the peak at t = 0.1 s
    still = np.stack([t, np.full(t.size, FT_SWL), np.full(t.size, FT_SWL), np.zeros(t.size)], axis=1)
    rows = rows_by_name(validation.flip_through_rows(t, p_star * RHO_G_HF, GAUGE_Z, still, RHO))
    window = (t >= 0.1 + 0.02) & (t <= 0.1 + 0.2)
    expected = np.diff(p_star[window, p3]).std() / p_star[window, p3].mean()
    assert rows["P3_step_noise"].simulated == pytest.approx(expected, rel=1e-12)
    assert rows["P3_hf_rms"].simulated == pytest.approx(0.01, rel=0.25)
    assert rows["wave_height_at_wall"].simulated == pytest.approx(0.0)
    assert rows["air_pocket_area"].simulated == 0.0
    short = validation.flip_through_rows(t[:3], p_star[:3] * RHO_G_HF, GAUGE_Z, np.zeros((0, 4)), RHO)
    for row in short:
        if row.metric in ("P3_step_noise", "P3_hf_rms", "crest_elevation", "trough_at_wall", "wave_height_at_wall",
                          "air_pocket_area"):
            assert math.isnan(row.simulated), row.metric
    empty = rows_by_name(validation.flip_through_rows([], np.zeros((0, len(FT_GAUGES))), GAUGE_Z, np.zeros((0, 4)),
                                                      RHO))
    assert all(math.isnan(row.simulated) for row in empty.values())


def test_measure_takes_the_crest_strip_the_water_at_the_wall_and_the_trapped_air():
    case = builtin_case(NAME)
    x_wall, dx = wall_x(case), 0.01
    # (x, z): in the crest strip (1 to 2.5 depths upstream) at 0.15 m and 0.30 m; outside it at 0.1 m
    # (the run-up) and 0.35 m; within 1.5 dx of the wall at 0.01 m, and beyond that at 0.02 m
    pos = np.array([[x_wall - 0.15, 0.20], [x_wall - 0.30, 0.22], [x_wall - 0.10, 0.60], [x_wall - 0.35, 0.40],
                    [x_wall - 0.01, 0.11], [x_wall - 0.02, 0.30]])
    sim = SimpleNamespace(time=1.1, inactive=np.zeros(len(pos), dtype=bool), particles=SimpleNamespace(pos=pos))
    measure = validation.SPECS[NAME].measure(case, dx)
    assert measure(sim) == (1.1, pytest.approx(0.22 + 0.5 * dx), pytest.approx(0.11 + 0.5 * dx), 0.0)
    sim.inactive[1] = True                                       # a frozen particle does not count
    assert measure(sim)[1] == pytest.approx(0.20 + 0.5 * dx)
    # a block of fluid against the wall with 4 x 3 particles missing: trapped air over the
    # 3 dx x 2 dx their centres span (test_metrics.py checks the measure itself)
    x, z = np.meshgrid(np.arange(x_wall - 0.2 + 0.5 * dx, x_wall, dx), np.arange(0.5 * dx, 0.2, dx))
    hole = (abs(x - (x_wall - 0.1)) < 2 * dx) & (abs(z - 0.1) < 1.5 * dx)
    block = np.stack([x[~hole], z[~hole]], axis=1)
    sim = SimpleNamespace(time=1.1, inactive=np.zeros(len(block), dtype=bool), particles=SimpleNamespace(pos=block))
    assert np.count_nonzero(hole) == 12 and measure(sim)[3] == pytest.approx(6 * dx * dx, rel=0.15)
