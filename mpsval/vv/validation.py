"""Validation against experiment (issue 13): the built-in validation cases, their metrics, each
with its rule, and the ``/validation/<case>``, ``/experiment/<case>`` and
``/solution_verification/<case>`` groups of the V&V archive (DESIGN §4). Each run is a task
(mpsval.vv.tasks) with its own archive; the metrics are computed from those archives, so a finished
run is read, not repeated.

Every metric row holds the simulated value, the reference, the error (simulated - reference) and a
check: ``met`` / ``missed`` for a metric with a target, ``reported`` for one without, and ``no
reference series`` when the reference is not available (a missing series is never a pass). A target
is ``gated`` where an issue states it; ``mpsval vv --strict`` fails on a gated row that is not met.
Nothing here is tuned on a reference: rules and windows are fixed before the comparison and the
same for every preset and resolution.

The pressure-quality metrics (moving average, step noise, high-frequency RMS) are those of
:mod:`mpsval.vv.metrics` (issue 12); the event metrics (first crossing, peak, duration, impulse,
window mean, RMS difference) are defined here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from mpsval.cases import Case
from mpsval.cases.builtin import builtin_case
from mpsval.vv import gci, metrics
from mpsval.vv import reference_data as ref
from mpsval.vv.tasks import RunRecord, Task, TaskOutcome, run_task

GRAVITY = 9.81
#: check flag values of a metric row
NO_REFERENCE, REPORTED, MISSED, MET = -2, -1, 0, 1
CHECK_MEANINGS = "no_reference_series reported missed met"
#: the 10 ms window of the smoothed peak and of the high-frequency RMS (issue 12)
SMOOTHING = 0.010


# --- metric functions ----------------------------------------------------------------------------
# step noise, high-frequency RMS and the moving average are those of mpsval.vv.metrics (issue 12);
# the event metrics below are this module's (tests/test_validation.py checks them on synthetic series).

def _safe(fn, *args, **kwargs) -> float:
    """fn(*args) or NaN when the series is too short for it (metrics raise ValueError then)."""
    try:
        return float(fn(*args, **kwargs))
    except ValueError:
        return math.nan


def smoothed(t, y, width: float) -> tuple[np.ndarray, np.ndarray]:
    """(t_k, centred moving average) of :func:`mpsval.vv.metrics.moving_average`, at the samples
    whose whole window lies inside the record; empty arrays for a record shorter than ``width``."""
    t = np.asarray(t, dtype=np.float64)
    if t.size < 2 or t[-1] - t[0] < width:
        return np.zeros(0), np.zeros(0)
    return metrics.moving_average(t, y, width)


def step_noise(t, y, span: tuple[float, float]) -> float:
    """:func:`mpsval.vv.metrics.step_noise` over ``span``; NaN when the run does not cover it."""
    return _safe(metrics.step_noise, t, y, span) if len(t) and t[-1] >= span[1] else math.nan


def hf_rms(t, y, span: tuple[float, float], width: float) -> float:
    """:func:`mpsval.vv.metrics.hf_rms` over ``span``; NaN when the run does not cover it."""
    return _safe(metrics.hf_rms, t, y, span, width) if len(t) and t[-1] >= span[1] else math.nan


def largest(y) -> float:
    return float(np.max(y)) if len(y) else math.nan


def window(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Boolean mask of the samples with t0 <= t <= t1."""
    t = np.asarray(t)
    return (t >= t0) & (t <= t1)


def first_crossing(t: np.ndarray, y: np.ndarray, threshold: float) -> float:
    """The first t at which y exceeds ``threshold``; NaN if it never does."""
    return ref.first_crossing(t, y, threshold)


def peak(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> tuple[float, float]:
    """(instant, value) of the maximum of y over [t0, t1]; NaNs if the window holds no sample."""
    mask = window(t, t0, t1)
    if not mask.any() or not math.isfinite(t0):
        return math.nan, math.nan
    k = int(np.argmax(np.where(mask, y, -np.inf)))
    return float(np.asarray(t)[k]), float(np.asarray(y)[k])


def duration_above_half(t: np.ndarray, y: np.ndarray, t_peak: float) -> float:
    """Length of the contiguous interval around ``t_peak`` over which y >= y(t_peak) / 2 (the full
    width at half maximum of a peak); NaN for a NaN peak."""
    if not math.isfinite(t_peak):
        return math.nan
    t, y = np.asarray(t), np.asarray(y)
    k = int(np.argmin(abs(t - t_peak)))
    half = 0.5 * y[k]
    lo = k
    while lo > 0 and y[lo - 1] >= half:
        lo -= 1
    hi = k
    while hi < len(y) - 1 and y[hi + 1] >= half:
        hi += 1
    return float(t[hi] - t[lo])


def impulse(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Trapezoid integral of y over [t0, t1] (y interpolated at the ends); NaN if t1 passes the
    series' end or t0 is NaN."""
    t, y = np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if not (math.isfinite(t0) and t1 <= t[-1] and t0 >= t[0]):
        return math.nan
    inner = window(t, t0, t1)
    ts = np.concatenate([[t0], t[inner], [t1]])
    ys = np.concatenate([[np.interp(t0, t, y)], y[inner], [np.interp(t1, t, y)]])
    return float(np.sum(0.5 * (ys[1:] + ys[:-1]) * np.diff(ts)))


def window_mean(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Mean of the samples in [t0, t1]; NaN when the series does not cover the window."""
    t = np.asarray(t)
    if t[0] > t0 or t[-1] < t1:
        return math.nan
    return float(np.mean(np.asarray(y)[window(t, t0, t1)]))


def rms_difference(t_sim, y_sim, t_ref, y_ref, t0: float, t1: float) -> float:
    """RMS of (simulated - reference) at the reference's samples in [t0, t1], the simulation
    interpolated linearly; NaN when the simulation does not cover the window."""
    t_sim = np.asarray(t_sim)
    if t_sim[0] > t0 or t_sim[-1] < t1:
        return math.nan
    mask = window(t_ref, t0, t1)
    diff = np.interp(np.asarray(t_ref)[mask], t_sim, y_sim) - np.asarray(y_ref)[mask]
    return float(np.sqrt(np.mean(diff ** 2)))


# --- metric rows ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Rule:
    """A metric's definition: unit, rule text, where the reference comes from, and its target
    (a test on the error, or None for a reported metric)."""

    unit: str
    text: str
    source: str
    target: Callable[[float, float], bool] | None = None


@dataclass
class Row:
    metric: str
    simulated: float
    reference: float
    gated: bool = False


def check_of(rule: Rule, simulated: float, reference: float) -> int:
    if not math.isfinite(reference):
        return NO_REFERENCE
    if rule.target is None:
        return REPORTED
    return MET if math.isfinite(simulated) and rule.target(simulated, reference) else MISSED


def within(tolerance: float) -> Callable[[float, float], bool]:
    return lambda s, r: abs(s - r) <= tolerance


def within_fraction(fraction: float) -> Callable[[float, float], bool]:
    return lambda s, r: abs(s - r) <= fraction * abs(r)


def at_most(bound: float) -> Callable[[float, float], bool]:
    return lambda s, r: s <= bound


def equal(s: float, r: float) -> bool:
    return s == r


# --- the cases ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class History:
    """What the report plots of a case: the pressure history at ``gauges`` as p/(rho g depth)
    (depth None: the top of the case's fluid) against t * time_scale, with the experiment's series
    of the same name overlaid when ``overlay``, and particle snapshots at ``instants``."""

    gauges: tuple[str, ...]
    depth: float | None
    time_scale: float = 1.0
    time_label: str = "t (s)"
    overlay: bool = False
    #: the key instants (s) at which the report shows snapshots (the nearest ones the run kept)
    instants: tuple[float, ...] = ()


@dataclass
class CaseSpec:
    """A validation case: its rules, what to record per step, how to compute its rows, and the
    reference series it uses (the /experiment group)."""

    name: str
    rules: dict[str, Rule]
    measure: Callable[[Case, float], Callable | None]
    rows: Callable[..., list[Row]]
    experiment: Callable[[Path | None], tuple[dict, xr.Dataset]]
    history: History
    ranked: Callable[[dict], list[tuple[str, str, float, float]]] | None = None
    note: str = ""
    #: metrics of the three-grid study (issue 14), when the profile runs three resolutions or more
    gci_metrics: tuple[str, ...] = ()


def _fluid(sim) -> np.ndarray:
    return np.flatnonzero(~sim.inactive)


# Hu & Kashiwagi ----------------------------------------------------------------------------------

HK_H = 0.12
HK_ARRIVAL = 0.1          # p/(rho g H) above which gauge A is wet
HK_FIRST_WINDOW = 0.05    # s after the arrival in which the first peak is sought
HK_SECOND_WINDOW = (0.60, 0.90)
HK_NOISE_WINDOW = (0.40, 0.70)
HK_PAPER = {"cmps-hs": "hu_kashiwagi_cmps_hs_paper", "cmps": "hu_kashiwagi_cmps_paper", "mps": "hu_kashiwagi_mps_paper"}
#: expected noise rank, 1 = quietest (the paper's claim MPS > CMPS > CMPS-HS)
HK_NOISE_RANK = {"cmps-hs": 1.0, "cmps": 2.0, "mps": 3.0}
HK_SMOOTH = f"p/(rho g H) at gauge A (H = {HK_H} m) smoothed by a centred {SMOOTHING * 1000:g} ms moving average"
HK_PEAK_RULE = (f"first peak: maximum of {HK_SMOOTH} within {HK_FIRST_WINDOW} s after the arrival (first raw "
                f"p/(rho g H) > {HK_ARRIVAL})")

HK_RULES = {
    "arrival_instant": Rule("s", f"first instant the raw p/(rho g H) at A exceeds {HK_ARRIVAL}", "no reference series"),
    "first_peak_instant": Rule("s", HK_PEAK_RULE + "; target |error| <= 0.006 s (the paper's own error), gated for "
                               "cmps-hs in the full profile (issue 13)", "Hu & Kashiwagi 2004 via the seed: 0.348 s",
                               within(0.006)),
    "first_peak_instant_vs_paper": Rule("s", HK_PEAK_RULE + "; against the paper's own result for the same preset "
                                        "(cmps-hs 0.342, cmps 0.338, mps 0.328 s); reported",
                                        "Gotoh & Khayyer 2008, Section 4.1 (mpsval/vv/data)"),
    "first_peak_magnitude": Rule("p/(rho g H)", HK_PEAK_RULE + "; value", "no reference series"),
    "first_peak_duration": Rule("s", "full width at half maximum of the smoothed first peak", "no reference series"),
    "second_peak_instant": Rule("s", f"maximum of {HK_SMOOTH} within {HK_SECOND_WINDOW[0]}-{HK_SECOND_WINDOW[1]} s; "
                                "reported (DESIGN §5: the second peak is an open question)",
                                "Hu & Kashiwagi 2004 via the seed: 0.750 s"),
    "second_peak_instant_vs_paper": Rule("s", "as second_peak_instant, against the paper's CMPS-HS 0.754 s; reported",
                                         "Gotoh & Khayyer 2008 CMPS-HS"),
    "second_peak_magnitude": Rule("p/(rho g H)", "value of that maximum", "no reference series"),
    "step_noise": Rule("1", f"std of step-to-step differences of p/(rho g H) at A over {HK_NOISE_WINDOW[0]}-"
                       f"{HK_NOISE_WINDOW[1]} s over its mean (issue 12)", "no reference series"),
    "hf_rms": Rule("p/(rho g H)", f"RMS of p/(rho g H) at A minus its centred 10 ms average over "
                   f"{HK_NOISE_WINDOW[0]}-{HK_NOISE_WINDOW[1]} s (issue 12)", "no reference series"),
    "hf_rms_rank": Rule("rank", "rank of hf_rms among mps, cmps, cmps-hs at the same resolution (1 = quietest); "
                        "target: the paper's order MPS > CMPS > CMPS-HS (issue 13)", "Gotoh & Khayyer 2008 Fig. 3",
                        equal),
    "step_noise_rank": Rule("rank", "rank of step_noise among mps, cmps, cmps-hs (1 = quietest); target the paper's "
                            "order (issue 13)", "Gotoh & Khayyer 2008 Fig. 3", equal),
}


def _hk_experiment(directory):
    facts = {n: ref.shipped(n) for n in ("hu_kashiwagi_experiment", *HK_PAPER.values())}
    return facts, _experiment_dataset(facts, "reference facts quoted by the seed paper (shipped in mpsval/vv/data); "
                                      "no digitised series of Hu & Kashiwagi (2004) is available")


def _hk_rows(record: RunRecord, facts: dict, preset: str, profile: str) -> list[Row]:
    rho_g_h = record.case.rho * GRAVITY * HK_H
    t, p = record.times, record.probe("A") / rho_g_h
    ts, smooth = smoothed(t, p, SMOOTHING)
    arrival = first_crossing(t, p, HK_ARRIVAL)
    t1, p1 = peak(ts, smooth, arrival, arrival + HK_FIRST_WINDOW)
    t2, p2 = peak(ts, smooth, *HK_SECOND_WINDOW) if t[-1] >= HK_SECOND_WINDOW[1] else (math.nan, math.nan)
    exp = facts["hu_kashiwagi_experiment"]
    paper = facts.get(HK_PAPER.get(preset, ""))
    paper_first = float(paper.y[0]) if paper is not None else math.nan
    cmps_hs = facts["hu_kashiwagi_cmps_hs_paper"]
    return [
        Row("arrival_instant", arrival, math.nan),
        Row("first_peak_instant", t1, float(exp.y[0]), gated=(preset == "cmps-hs" and profile == "full")),
        Row("first_peak_instant_vs_paper", t1, paper_first),
        Row("first_peak_magnitude", p1, math.nan),
        Row("first_peak_duration", duration_above_half(ts, smooth, t1), math.nan),
        Row("second_peak_instant", t2, float(exp.y[1])),
        Row("second_peak_instant_vs_paper", t2, float(cmps_hs.y[1])),
        Row("second_peak_magnitude", p2, math.nan),
        Row("step_noise", step_noise(t, p, HK_NOISE_WINDOW), math.nan),
        Row("hf_rms", hf_rms(t, p, HK_NOISE_WINDOW, SMOOTHING), math.nan),
    ]


def _rank_rows(by_preset: dict[str, dict[str, float]], metric: str, rank_metric: str) -> list:
    """(preset, metric, simulated rank, expected rank) of ``metric`` among the ranked presets that ran."""
    ranked = [p for p in HK_NOISE_RANK if p in by_preset]
    values = np.array([by_preset[p].get(metric, math.nan) for p in ranked])
    out = []
    for k, preset in enumerate(ranked):
        if len(ranked) < 2 or not np.isfinite(values).all():
            out.append((preset, rank_metric, math.nan, HK_NOISE_RANK[preset]))
            continue
        out.append((preset, rank_metric, float(1 + np.sum(values < values[k])), HK_NOISE_RANK[preset]))
    return out


def _hk_ranked(by_preset):
    return _rank_rows(by_preset, "hf_rms", "hf_rms_rank") + _rank_rows(by_preset, "step_noise", "step_noise_rank")


# Lobovsky ----------------------------------------------------------------------------------------

LB_H = ref.LOBOVSKY_H
LB_SCALE = math.sqrt(GRAVITY / LB_H)           # t* = t LB_SCALE
LB_SENSORS = ("sensor1", "sensor2", "sensor3", "sensor4")
LB_IMPACT = 0.1                                 # p* threshold of the impact instant
LB_IMPACT_TOLERANCE = 0.005 * LB_SCALE          # 5 ms in t*
LB_IMPULSE_WINDOW = 0.5                         # t* after each series' own impact instant
LB_MEAN_WINDOW = (0.55 * LB_SCALE, 0.80 * LB_SCALE)
LB_RMS_WINDOW = (2.0, 6.5)
LB_LEVEL_WINDOW = (0.1, 6.5)          # from t* = 0.1: the first simulated sample follows the first step
LB_LEVEL_SAMPLE = 0.0190613 / LB_SCALE          # s, the experiment's level sampling
LB_EXPERIMENT_MEANS_NOTE = "experiment 0.72 / 0.68 / 0.61 / 0.55 (issue 12)"
LB_SMOOTH = f"{SMOOTHING * 1000:g} ms centred moving average"


def _lb_rules() -> dict[str, Rule]:
    rules = {}
    src = "Lobovsky et al. 2014 Fig. 18, one repetition (peak event 5), via TNL-SPH"
    for k, s in enumerate(LB_SENSORS, start=1):
        gated_instant = k <= 3
        rules[f"{s}_impact_instant"] = Rule(
            "t sqrt(g/H)", f"first t* at which the raw p* exceeds {LB_IMPACT}"
            + (f"; target |error| <= 5 ms = {LB_IMPACT_TOLERANCE:.4f} (issue 13, sensors 1-3)" if gated_instant
               else "; reported"), src, within(LB_IMPACT_TOLERANCE) if gated_instant else None)
        rules[f"{s}_smoothed_peak"] = Rule(
            "p/(rho g H)", f"maximum of the {LB_SMOOTH} of p* (a single repetition: raw peaks scatter)"
            + ("; target within 20 % of the experiment's (issue 12)" if k == 1 else "; reported"), src,
            within_fraction(0.20) if k == 1 else None)
        rules[f"{s}_impulse"] = Rule("t sqrt(g/H) p/(rho g H)", f"integral of p* dt* over [impact, impact + "
                                     f"{LB_IMPULSE_WINDOW}] t*, each series from its own impact instant; reported", src)
        rules[f"{s}_mean"] = Rule("p/(rho g H)", f"mean p* over t = 0.55-0.80 s (t* = {LB_MEAN_WINDOW[0]:.3f}-"
                                  f"{LB_MEAN_WINDOW[1]:.3f}); target within 15 % (issue 12; {LB_EXPERIMENT_MEANS_NOTE})",
                                  src, within_fraction(0.15))
        rules[f"{s}_rms_error"] = Rule("p/(rho g H)", f"RMS of smoothed simulated - smoothed experimental p* "
                                       f"({LB_SMOOTH}) over t* = {LB_RMS_WINDOW[0]}-{LB_RMS_WINDOW[1]}; reported", src)
    rules["sensor1_step_noise"] = Rule("1", "std of step-to-step differences of p* at sensor 1 over t = 0.55-0.80 s "
                                       "over its mean; target <= 0.05 (issue 12; the experiment, at 20 kHz, is "
                                       "the reference column)", src, at_most(0.05))
    rules["sensor1_hf_rms"] = Rule("p/(rho g H)", "RMS of p* minus its 10 ms centred average at sensor 1 over "
                                   "t = 0.55-0.80 s; reported", src)
    lsrc = "Lobovsky et al. 2014 Fig. 16 via TNL-SPH (mean of the repetitions in the data directory)"
    for g in ref.LOBOVSKY_LEVEL_GAUGES:
        rules[f"{g}_level_rms_error"] = Rule(
            "h/H", f"RMS of simulated - experimental h/H over t* = {LB_LEVEL_WINDOW[0]}-{LB_LEVEL_WINDOW[1]}; simulated "
            "level = highest fluid particle top (z + l0/2) within l0 of the gauge's x, 0 when none; sampled every "
            f"{LB_LEVEL_SAMPLE * 1000:.2f} ms; reported (the levels may not share the pressure series' time "
            "origin, see /experiment)", lsrc)
        rules[f"{g}_arrival_instant"] = Rule(
            "t sqrt(g/H)", "first t* with h/H > 0.02 (H1: h/H < 0.98); reported", lsrc)
    return rules


def _lb_experiment(directory):
    if directory is None:
        return None, _missing_dataset("no reference series: no data directory (--data-dir / $MPSVAL_DATA)")
    try:
        pressure = ref.lobovsky_pressure(directory)
        levels = ref.lobovsky_water_levels(directory)
        origins = ref.lobovsky_time_origins(directory)
    except (FileNotFoundError, OSError, ValueError) as error:
        return None, _missing_dataset(f"no reference series: {error}")
    series = {**pressure, **{s.name: s for group in levels.values() for s in group}}
    ds = _experiment_dataset(series, "Lobovsky et al. 2014: 20 kHz pressure (ONE repetition, peak event 5) and "
                             "water levels, as redistributed by TNL-SPH")
    ds.attrs.update({f"time_origin_check_{k}": v for k, v in origins.items()})
    ds.attrs["time_origin_check"] = (
        f"front arrival at H2/H3/H4 {origins['arrival_H2']:.3f}/{origins['arrival_H3']:.3f}/{origins['arrival_H4']:.3f} s, "
        f"impact at sensor 1 {origins['impact_sensor1']:.4f} s: the front would cover H4 -> wall at "
        f"{origins['speed_H4_wall']:.2f} m/s against {origins['speed_H3_H4']:.2f} m/s from H3 to H4 and the bound "
        f"2 sqrt(gH) = {origins['ritter_bound']:.2f} m/s, so the water-level and pressure series do NOT share a "
        "time origin; each is compared with the simulation on its own time axis and the level errors are "
        "reported, not gated")
    return {"pressure": pressure, "levels": levels}, ds


def _lb_measure(case: Case, dx: float):
    gauges = np.array(list(ref.LOBOVSKY_LEVEL_GAUGES.values()))
    state = {"next": 0.0}

    def measure(sim):
        if sim.time + 1e-12 < state["next"]:
            return None
        state["next"] += LB_LEVEL_SAMPLE * (1 + math.floor((sim.time - state["next"]) / LB_LEVEL_SAMPLE))
        fluid = _fluid(sim)
        x, z = sim.particles.pos[fluid, 0], sim.particles.pos[fluid, 1]
        near = np.abs(x[None, :] - gauges[:, None]) <= dx
        top = np.where(near, z[None, :] + 0.5 * dx, 0.0).max(axis=1, initial=0.0)
        return sim.time, top
    return measure


def _lb_rows(record: RunRecord, refs, preset: str, profile: str) -> list[Row]:
    rho_g_h = record.case.rho * GRAVITY * LB_H
    t = record.times * LB_SCALE
    rows = []
    pressure = refs["pressure"] if refs else {}
    for k, s in enumerate(LB_SENSORS, start=1):
        p = record.probe(s) / rho_g_h
        e = pressure.get(s)
        te, pe = (e.x, e.y) if e is not None else (None, None)
        nan = math.nan

        def of_ref(fn, *args, te=te, pe=pe):
            return fn(te, pe, *args) if te is not None else math.nan
        ts, smooth = smoothed(t, p, SMOOTHING * LB_SCALE)
        tse, smooth_e = smoothed(te, pe, SMOOTHING * LB_SCALE) if te is not None else (None, None)
        t_imp, te_imp = first_crossing(t, p, LB_IMPACT), of_ref(first_crossing, LB_IMPACT)
        rows += [
            Row(f"{s}_impact_instant", t_imp, te_imp, gated=k <= 3),
            Row(f"{s}_smoothed_peak", largest(smooth), largest(smooth_e) if smooth_e is not None else nan,
                gated=k == 1),
            Row(f"{s}_impulse", impulse(t, p, t_imp, t_imp + LB_IMPULSE_WINDOW),
                of_ref(impulse, te_imp, te_imp + LB_IMPULSE_WINDOW)),
            Row(f"{s}_mean", window_mean(t, p, *LB_MEAN_WINDOW), of_ref(window_mean, *LB_MEAN_WINDOW), gated=True),
            Row(f"{s}_rms_error", rms_difference(ts, smooth, tse, smooth_e, *LB_RMS_WINDOW)
                if te is not None and len(ts) else nan, 0.0 if te is not None else nan),
        ]
        if k == 1:
            rows.append(Row("sensor1_step_noise", step_noise(t, p, LB_MEAN_WINDOW),
                            step_noise(te, pe, LB_MEAN_WINDOW) if te is not None else nan, gated=True))
            rows.append(Row("sensor1_hf_rms", hf_rms(t, p, LB_MEAN_WINDOW, SMOOTHING * LB_SCALE),
                            hf_rms(te, pe, LB_MEAN_WINDOW, SMOOTHING * LB_SCALE) if te is not None else nan))
    samples = record.samples  # rows (t, level at H1..H4), see _lb_measure
    ts = samples[:, 0] * LB_SCALE if len(samples) else np.zeros(0)
    levels = samples[:, 1:] / LB_H if len(samples) else np.zeros((0, 4))
    for g_index, g in enumerate(ref.LOBOVSKY_LEVEL_GAUGES):
        repetitions = refs["levels"].get(g, []) if refs else []
        h = levels[:, g_index]
        crossing = (lambda x, y: first_crossing(x, 1.0 - np.asarray(y), 0.02)) if g == "H1" else \
            (lambda x, y: first_crossing(x, y, 0.02))
        if repetitions and len(ts) > 2:
            grid = repetitions[0].x
            mean = np.mean([np.interp(grid, r.x, r.y) for r in repetitions], axis=0)
            rows.append(Row(f"{g}_level_rms_error", rms_difference(ts, h, grid, mean, *LB_LEVEL_WINDOW), 0.0))
            rows.append(Row(f"{g}_arrival_instant", crossing(ts, h), min(crossing(r.x, r.y) for r in repetitions)))
        else:
            rows.append(Row(f"{g}_level_rms_error", math.nan, 0.0 if repetitions else math.nan))
            rows.append(Row(f"{g}_arrival_instant", crossing(ts, h) if len(ts) else math.nan,
                            min(crossing(r.x, r.y) for r in repetitions) if repetitions else math.nan))
    return rows


# surge front ---------------------------------------------------------------------------------------

SURGE_Z_MAX = 3.0


def _surge_rules() -> dict[str, Rule]:
    src = "Martin & Moyce 1952 (a = 1.125 in, 2.25 in) and Koshizuka & Oka 1996 (two digitisations), ../shared/data"
    band = ("at every experimental T with Z <= 3 (T = t sqrt(2g/L), Z = x_front/L, x_front = leading fluid particle "
            "centre + l0/2): distance of the simulated Z outside the band [lowest experiment - l0/L, highest "
            "experiment + l0/L] (the front is resolved to one spacing)")
    return {
        "front_band_excess": Rule("x/L", band + "; target 0 (within the scatter of the experiments up to x/L = 3, "
                                  "every preset; issue 13)", src, lambda s, r: s <= r),
        "front_excess_over_highest": Rule("x/L", "max over the same times of Z - highest experiment, no margin; "
                                          "reported", src),
        "front_T_at_3": Rule("t sqrt(2g/L)", "T at which the simulated front reaches Z = 3, against the mean T of "
                             "the experiments there; reported", src),
    }


def _surge_experiment(directory):
    if directory is None:
        return None, _missing_dataset("no reference series: no data directory (--data-dir / $MPSVAL_DATA)")
    try:
        series = ref.surge_front(directory)
    except (FileNotFoundError, OSError, ValueError) as error:
        return None, _missing_dataset(f"no reference series: {error}")
    wrapped = {s.name: ref.ReferenceSeries(s.name, {"source": s.source, "experiment": str(s.experiment)},
                                           ("T", "Z"), ("t sqrt(2g/L)", "x/L"), s.T, s.Z) for s in series}
    return series, _experiment_dataset(wrapped, "surge front of a collapsing column, n^2 = 2, in Martin & Moyce's "
                                       "variables; the Koshizuka & Oka MPS series is a computation (not in the band)")


def _surge_measure(case: Case, dx: float):
    width = case.fluid[0].bounds()[2] - case.fluid[0].bounds()[0]
    return lambda sim: (sim.time * math.sqrt(2.0 * GRAVITY / width),
                        (sim.particles.pos[_fluid(sim), 0].max() + 0.5 * dx) / width)


def _surge_rows(record: RunRecord, series, preset: str, profile: str) -> list[Row]:
    width = record.case.fluid[0].bounds()[2] - record.case.fluid[0].bounds()[0]
    samples = record.samples.reshape(-1, 2)  # rows (T, Z), see _surge_measure
    T = np.concatenate([[0.0], samples[:, 0]])
    Z = np.concatenate([[1.0], samples[:, 1]])
    if not series:
        return [Row("front_band_excess", math.nan, math.nan, gated=True), Row("front_excess_over_highest", math.nan,
                math.nan), Row("front_T_at_3", math.nan, math.nan)]
    experiments = [s for s in series if s.experiment]
    times = np.unique(np.concatenate([s.T[s.Z <= SURGE_Z_MAX] for s in experiments]))
    times = times[times > 0.0]
    low, high, _ = ref.envelope(experiments, times)
    simulated = np.interp(times, T, Z, right=np.nan)
    margin = record.dx / width
    outside = np.maximum.reduce([simulated - (high + margin), (low - margin) - simulated, np.zeros_like(simulated)])
    excess = float(np.max(outside)) if np.isfinite(simulated).all() else math.nan
    reach = first_crossing(T, Z, SURGE_Z_MAX)
    exp_reach = float(np.mean([np.interp(SURGE_Z_MAX, s.Z, s.T) for s in experiments if s.Z.max() >= SURGE_Z_MAX]))
    return [Row("front_band_excess", excess, 0.0, gated=True),
            Row("front_excess_over_highest", float(np.nanmax(simulated - high)) if np.isfinite(simulated).any()
                else math.nan, 0.0),
            Row("front_T_at_3", reach, exp_reach)]


# hydrostatic -------------------------------------------------------------------------------------

def _hydro_rules() -> dict[str, Rule]:
    src = "analytical: p = rho g (H - z)"
    return {
        "field_error": Rule("p/(rho g H)", "RMS over fluid particles of (p - rho g (H - z))/(rho g H), averaged over "
                            "the steps of the second half of the run; target <= 0.01 (issue 12)", src,
                            lambda s, r: s <= 0.01),
        "gauge_mean_error": Rule("p/(rho g H)", "mean bottom-gauge p/(rho g H) over the second half minus 1; reported",
                                 src),
        "gauge_step_noise": Rule("1", "std of step-to-step differences of the bottom gauge's p/(rho g H) over the second "
                                 "half over its mean; target <= 0.02 (issue 12)", src, at_most(0.02)),
        "gauge_hf_rms": Rule("p/(rho g H)", "RMS of the gauge's p/(rho g H) minus its 10 ms centred average over the "
                             "second half; reported", src),
        "wall_particle_error": Rule("1", "mean pressure of the wall particle nearest the gauge over the second half "
                                    "over rho g (H - z_wall) minus 1; target within 2 % (issue 12)", src,
                                    lambda s, r: abs(s) <= 0.02),
        "rms_velocity_end": Rule("sqrt(g H)", "RMS fluid speed at the last step over sqrt(g H); target <= 1e-3 "
                                 "(issue 12, every preset)", src, at_most(1e-3)),
    }


def _hydro_experiment(directory):
    return {}, xr.Dataset(attrs={"reference": "analytical: p = rho g (H - z); no measured series",
                                 "status": "analytical"})


def _hydro_measure(case: Case, dx: float):
    depth = max(shape.bounds()[3] for shape in case.fluid)

    def measure(sim):
        fluid = _fluid(sim)
        return sim.time, metrics.hydrostatic_field_error(sim.particles.pos[fluid, 1], sim.particles.p[fluid],
                                                         case.rho, -case.gravity[1], depth)
    return measure


def _hydro_rows(record: RunRecord, refs, preset: str, profile: str) -> list[Row]:
    case = record.case
    depth = max(shape.bounds()[3] for shape in case.fluid)
    rho_g = case.rho * -case.gravity[1]
    t = record.times
    t_half = 0.5 * t[-1]
    second = window(t, t_half, t[-1])
    field_t, field = record.samples.reshape(-1, 2).T  # rows (t, field error), see _hydro_measure
    p = record.probe(case.gauges[0].name) / (rho_g * depth)
    z_wall = record.nearest_wall_z[0]
    wall = record.pressure_nearest_wall[:, 0] / (rho_g * (depth - z_wall))
    speed = metrics.rms_speed(record.final_vel[record.final_fluid]) / math.sqrt(GRAVITY * depth)
    enough = second.sum() >= 3
    nan = math.nan
    return [
        Row("field_error", float(field[field_t >= t_half].mean()) if enough else nan, 0.0, gated=True),
        Row("gauge_mean_error", float(p[second].mean() - 1.0) if enough else nan, 0.0),
        Row("gauge_step_noise", step_noise(t, p, (t_half, t[-1])) if enough else nan, 0.0, gated=True),
        Row("gauge_hf_rms", hf_rms(t, p, (t_half, t[-1]), SMOOTHING) if enough else nan, 0.0),
        Row("wall_particle_error", float(wall[second].mean() - 1.0) if enough else nan, 0.0, gated=True),
        Row("rms_velocity_end", speed, 0.0, gated=True),
    ]


# flip-through (Hattori et al. 1994) ------------------------------------------------------------------

#: maximum wave height and speed of sound of the normalisation p* = p/(rho g H_F), t* = t C_s/H_F
#: (the seed, Section 4.2; mpsval/vv/data/hattori_flip_through.csv)
FT_H_F = 0.069
FT_C_S = 1500.0
#: still-water depth at the wall (the seed), which on the built-in flume's flat bed is also the
#: still-water level above the bed (mpsval/cases/flip-through-hattori)
FT_DEPTH = 0.125
FT_SWL = FT_DEPTH
#: the wall gauges, bottom to top, 0.02 m apart; P3 at the still-water level
FT_GAUGES = ("P1", "P2", "P3", "P4", "P5", "P6")
FT_P3 = "P3"
FT_ONSET = 0.5            # p* at P3 whose first crossing is the stated time origin of the rise
FT_NOISE_AFTER = (0.02, 0.20)   # s after the P3 peak: the window of the noise metrics
#: m upstream of the wall: where the incident crest is measured (the piston's final face is 0.53 m,
#: over 4 depths, from the wall)
FT_STRIP = (1.0 * FT_DEPTH, 2.5 * FT_DEPTH)
FT_WALL_STRIP = 1.5       # particle spacings from the wall: the fluid whose top is the water level at the wall
#: the box of the air-pocket measure: the last 2 still-water depths before the wall, bed to 0.45 m
FT_AIR_BOX = (2.0 * FT_DEPTH, 0.45)
FT_AIR_BEFORE = 0.05      # s before the overall peak: the approach over which the pocket is measured
FT_TARGET = 0.5           # |z_max - SWL| / H_F at most (issue 13, item 4)
FT_PEAK = "the instant of the largest raw p* over all wall gauges (P1-P6)"
FT_SRC = "Hattori et al. 1994 via the seed, Section 4.2 (mpsval/vv/data/hattori_flip_through.csv)"


def _ft_rules() -> dict[str, Rule]:
    rules = {
        "P3_peak_magnitude": Rule("p/(rho g H_F)", "largest raw p* at P3 over the run; no measured magnitude is "
                                  "shipped", "no reference series"),
        "P3_peak_instant": Rule("t C_s/H_F", "t* of that maximum from the start of the run (the piston starts at "
                                "t = 0); reported", "no reference series"),
        "P3_rise_time": Rule("t C_s/H_F", f"t* of the P3 maximum minus t* of the first instant P3's raw p* exceeds "
                             f"{FT_ONSET} (the stated origin); reported against Hattori's peak at t* = 200, whose "
                             "time origin the seed does not give, so the two are comparable only if Hattori's "
                             "origin is near the onset of the rise", FT_SRC),
    }
    for g in FT_GAUGES:
        rules[f"{g}_profile_at_peak"] = Rule("p/(rho g H_F)", f"raw p* at {g} at {FT_PEAK}; reported",
                                             "no reference series")
    rules["max_pressure_elevation"] = Rule(
        "H_F", f"(z of the gauge holding the largest raw p* over all gauges and steps - SWL) / H_F, SWL = "
        f"{FT_SWL} m (the still-water level, at P3); target |value| <= {FT_TARGET} (the maximum within H_F/2 of "
        "the still-water level, Cooker & Peregrine 1992 via the seed; issue 13), gated for every preset", FT_SRC,
        lambda s, r: abs(s - r) <= FT_TARGET)
    rules["crest_elevation"] = Rule(
        "H_F", f"highest fluid particle top (z + l0/2) with x between {FT_STRIP[1] / FT_DEPTH:g} and "
        f"{FT_STRIP[0] / FT_DEPTH:g} still-water depths upstream of the wall, minus SWL, over H_F; maximum over the "
        f"steps up to {FT_PEAK} (the incident crest passing, before it reaches the wall); reported",
        "no reference series")
    rules["trough_at_wall"] = Rule(
        "H_F", f"lowest water level at the wall (top of the fluid within {FT_WALL_STRIP:g} l0 of it) over the steps up "
        f"to {FT_PEAK}, minus SWL, over H_F: the trough the crest meets; reported", "no reference series")
    rules["wave_height_at_wall"] = Rule(
        "H_F", "crest_elevation - trough_at_wall: the crest-to-trough height of the wave that strikes the wall; "
        "reported against the seed's maximum wave height H_F (1 in these units)", FT_SRC)
    rules["air_pocket_area"] = Rule(
        "H_F^2", f"largest area of air enclosed by the fluid within {FT_AIR_BOX[0] / FT_DEPTH:g} still-water depths "
        f"of the wall, bed to z = {FT_AIR_BOX[1]:g} m (mpsval.vv.metrics.trapped_air_area), over the "
        f"{1000 * FT_AIR_BEFORE:g} ms before {FT_PEAK}, over H_F^2; reported: a flip-through traps none, so this "
        "stays at the size of the gaps between disordered particles (about l0^2)", "no reference series")
    rules["P3_step_noise"] = Rule("1", f"std of step-to-step differences of p* at P3 over {FT_NOISE_AFTER[0]}-"
                                  f"{FT_NOISE_AFTER[1]} s after its maximum over its mean (issue 12)",
                                  "no reference series")
    rules["P3_hf_rms"] = Rule("p/(rho g H_F)", f"RMS of p* at P3 minus its centred 10 ms average over "
                              f"{FT_NOISE_AFTER[0]}-{FT_NOISE_AFTER[1]} s after its maximum (issue 12)",
                              "no reference series")
    return rules


def _ft_experiment(directory):
    facts = {"hattori_flip_through": ref.shipped("hattori_flip_through")}
    return facts, _experiment_dataset(facts, "the facts the seed quotes from Hattori et al. (1994): P3 at the "
                                      "still-water level 0.125 m above the bed, its peak at t* = 200; no digitised "
                                      "series")


def _ft_measure(case: Case, dx: float):
    wall = next(g.position[0] for g in case.gauges if g.name == FT_P3)
    box = (wall - FT_AIR_BOX[0], 0.0, wall, FT_AIR_BOX[1])

    def measure(sim):
        fluid = _fluid(sim)
        x, z = sim.particles.pos[fluid, 0], sim.particles.pos[fluid, 1]
        strip = (x >= wall - FT_STRIP[1]) & (x <= wall - FT_STRIP[0])
        at_wall = x >= wall - FT_WALL_STRIP * dx
        return (sim.time, float(z[strip].max() + 0.5 * dx) if strip.any() else math.nan,
                float(z[at_wall].max() + 0.5 * dx) if at_wall.any() else math.nan,
                metrics.trapped_air_area(x, z, dx, box))
    return measure


def flip_through_peak(p) -> tuple[int, int]:
    """(step, gauge) of the largest p over all gauges and steps of ``p`` (steps x gauges); (-1, -1)
    when p holds no finite value."""
    p = np.asarray(p, dtype=np.float64)
    if p.size == 0 or not np.isfinite(p).any():
        return -1, -1
    step, gauge = np.unravel_index(int(np.nanargmax(p)), p.shape)
    return int(step), int(gauge)


def flip_through_rows(t, p, z_gauges, samples, rho: float, swl: float = FT_SWL) -> list[Row]:
    """The rows of the flip-through case from the wall pressures ``p`` (Pa, steps x FT_GAUGES at
    elevations ``z_gauges``, m) sampled at ``t`` (s) and the per-step ``samples`` of
    :func:`_ft_measure` (rows: t in s, highest surface in the crest strip in m, water level at the
    wall in m, trapped air in m^2); NaN where the record is too short for a metric."""
    nan = math.nan
    t = np.asarray(t, dtype=np.float64)
    p_star = np.asarray(p, dtype=np.float64).reshape(len(t), len(FT_GAUGES)) / (rho * GRAVITY * FT_H_F)
    scale = FT_C_S / FT_H_F
    step, gauge = flip_through_peak(p_star)
    p3 = p_star[:, FT_GAUGES.index(FT_P3)]
    k3 = int(np.argmax(p3)) if p3.size else -1
    t3, peak3 = (float(t[k3]), float(p3[k3])) if k3 >= 0 else (nan, nan)
    onset = first_crossing(t[: k3 + 1], p3[: k3 + 1], FT_ONSET) if k3 >= 0 else nan
    hattori = ref.shipped("hattori_flip_through")
    rows = [Row("P3_peak_magnitude", peak3, nan),
            Row("P3_peak_instant", t3 * scale, nan),
            Row("P3_rise_time", (t3 - onset) * scale, float(hattori.y[0]))]
    rows += [Row(f"{g}_profile_at_peak", float(p_star[step, n]) if step >= 0 else nan, nan)
             for n, g in enumerate(FT_GAUGES)]
    rows.append(Row("max_pressure_elevation", (z_gauges[gauge] - swl) / FT_H_F if gauge >= 0 else nan, 0.0,
                    gated=True))
    sample_t, crest, wall_level, air = np.asarray(samples, dtype=np.float64).reshape(-1, 4).T
    before = sample_t <= t[step] if step >= 0 else np.zeros(sample_t.shape, dtype=bool)

    def extreme(reduce, values, where):
        where = where & np.isfinite(values)
        return float(reduce(values[where])) if where.any() else nan

    crest_elevation = (extreme(np.max, crest, before) - swl) / FT_H_F
    trough = (extreme(np.min, wall_level, before) - swl) / FT_H_F
    rows += [Row("crest_elevation", crest_elevation, nan), Row("trough_at_wall", trough, nan),
             Row("wave_height_at_wall", crest_elevation - trough, 1.0),
             Row("air_pocket_area", extreme(np.max, air, before & (sample_t >= t[step] - FT_AIR_BEFORE))
                 / FT_H_F ** 2 if step >= 0 else nan, nan)]
    span = (t3 + FT_NOISE_AFTER[0], t3 + FT_NOISE_AFTER[1])
    rows.append(Row("P3_step_noise", step_noise(t, p3, span) if k3 >= 0 else nan, nan))
    rows.append(Row("P3_hf_rms", hf_rms(t, p3, span, SMOOTHING) if k3 >= 0 else nan, nan))
    return rows


def _ft_rows(record: RunRecord, facts, preset: str, profile: str) -> list[Row]:
    case = record.case
    z = {g.name: g.position[1] for g in case.gauges}
    p = np.stack([record.probe(g) for g in FT_GAUGES], axis=1)
    return flip_through_rows(record.times, p, [z[g] for g in FT_GAUGES], record.samples, case.rho)


# --- experiment datasets ------------------------------------------------------------------------------

def _variable_name(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_")


def _experiment_dataset(series: dict[str, ref.ReferenceSeries], summary: str) -> xr.Dataset:
    """One pair of variables per series (``<name>_x``, ``<name>_y`` over ``<name>_sample``), with
    the series' header lines as attributes."""
    data = {}
    for key, s in series.items():
        name = _variable_name(key)
        attrs = {k: str(v) for k, v in s.meta.items()}
        attrs["file"] = str(s.path)
        data[f"{name}_x"] = (f"{name}_sample", s.x, {"long_name": s.names[0], "units": s.units[0], **attrs})
        data[f"{name}_y"] = (f"{name}_sample", s.y, {"long_name": s.names[1], "units": s.units[1], **attrs})
    return xr.Dataset(data, attrs={"summary": summary, "status": "reference series present"})


def _missing_dataset(reason: str) -> xr.Dataset:
    return xr.Dataset(attrs={"status": "no reference series", "reason": reason})


SPECS: dict[str, CaseSpec] = {
    "dam-break-hu-kashiwagi": CaseSpec(
        "dam-break-hu-kashiwagi", HK_RULES, lambda case, dx: None, _hk_rows, _hk_experiment,
        History(("A",), HK_H, instants=(0.2, 0.34, 0.5, 0.75)),
        _hk_ranked,
        note="RECONSTRUCTION of DESIGN §5 (tank 1.18 m, column 0.68 x 0.12 m, gauge A 0.01 m up the right wall), "
             "not checked against the primary source; references are the instants the seed paper quotes",
        gci_metrics=("first_peak_instant", "first_peak_magnitude")),
    "dam-break-lobovsky": CaseSpec("dam-break-lobovsky", _lb_rules(), _lb_measure, _lb_rows, _lb_experiment,
                                   History(LB_SENSORS, LB_H, LB_SCALE, "t sqrt(g/H)", overlay=True,
                                           instants=(0.2, 0.45, 0.6, 0.8)),
                                   note="Lobovsky et al. 2014; pressure: one repetition (peak event 5), so smoothed "
                                        "peaks and plateau means are compared, not raw peaks",
                                   gci_metrics=("sensor1_impact_instant", "sensor1_smoothed_peak",
                                                *(f"{s}_mean" for s in LB_SENSORS))),
    "surge-front": CaseSpec("surge-front", _surge_rules(), _surge_measure, _surge_rows, _surge_experiment,
                            History((), None, instants=(0.1, 0.2, 0.3, 0.4)),
                            note="column L x 2L (n^2 = 2), L = 0.146 m"),
    "hydrostatic": CaseSpec("hydrostatic", _hydro_rules(), _hydro_measure, _hydro_rows, _hydro_experiment,
                            History(("bottom",), None, instants=(0.5, 2.0)),
                            note="still water, H = 0.2 m; window: second half of the run",
                            gci_metrics=("gauge_mean_error", "field_error")),
    "flip-through-hattori": CaseSpec(
        "flip-through-hattori", _ft_rules(), _ft_measure, _ft_rows, _ft_experiment,
        History(FT_GAUGES, FT_H_F, FT_C_S / FT_H_F, "t C_s/H_F", instants=(1.1, 1.2, 1.25, 1.3)),
        note="a DESIGNED flume (the seed gives no flume, slope or wave): still water 0.125 m deep on a flat bed, a "
             "piston that pulls back (a trough) then pushes (a crest), the wall where the crest's front arrives "
             "vertical as the trough rises up it; the seed's Hattori facts normalise p* and t*"),
}


# --- running ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CaseRuns:
    """Resolutions (dx in m) and end time of one case in a profile."""

    resolutions: tuple[float, ...]
    t_end: float
    max_steps: int | None = None


def tasks_of(name: str, runs: CaseRuns, presets: tuple[str, ...]) -> list[Task]:
    return [Task(name, preset, dx, runs.t_end, runs.max_steps) for dx in runs.resolutions for preset in presets]


def execute(task: Task, campaign_dir: Path, threads: int | None = None) -> TaskOutcome:
    """Runs (or reuses) one task with its case's measurements: the function the campaign's
    workers call."""
    return run_task(task, campaign_dir, SPECS[task.case].measure, threads)


def run_case(name: str, runs: CaseRuns, presets: tuple[str, ...], profile: str, data_dir: Path | None,
             campaign_dir: Path, log: Callable[[str], None] = print) -> dict[str, xr.Dataset]:
    """Runs one case's tasks here, one after the other (the campaign runs them on Dask), then
    :func:`assemble_case`."""
    outcomes = {}
    for task in tasks_of(name, runs, presets):
        outcomes[task] = outcome = execute(task, campaign_dir)
        log(f"  {name} {task.preset} dx = {task.dx:g} m: {outcome.status}, {outcome.wall_seconds:.1f} s"
            + (" (reused)" if outcome.reused else ""))
    return assemble_case(name, runs, presets, profile, data_dir, campaign_dir, outcomes)


def assemble_case(name: str, runs: CaseRuns, presets: tuple[str, ...], profile: str, data_dir: Path | None,
                  campaign_dir: Path, outcomes: dict[Task, TaskOutcome]) -> dict[str, xr.Dataset]:
    """The ``validation/<name>`` and ``experiment/<name>`` groups (and ``solution_verification/<name>``
    for three resolutions or more) from the runs' archives in ``campaign_dir``. ``outcomes`` holds the
    tasks' reports; a task missing from it, or without an archive, counts as failed. ``data_dir``
    None: the series it would hold are recorded as "no reference series"."""
    spec = SPECS[name]
    case = builtin_case(name)
    refs, experiment = spec.experiment(data_dir)
    experiment.attrs["case_note"] = spec.note
    metrics = list(spec.rules)
    shape = (len(metrics), len(presets), len(runs.resolutions))
    simulated, reference = np.full(shape, np.nan), np.full(shape, np.nan)
    gated = np.zeros(shape, dtype=np.int8)
    seconds = np.full(shape[1:], np.nan)
    steps = np.zeros(shape[1:], dtype=np.int64)
    status = np.full(shape[1:], "failed: the task did not report", dtype=object)
    archives = np.full(shape[1:], "", dtype=object)
    for r, dx in enumerate(runs.resolutions):
        by_preset: dict[str, dict[str, float]] = {}
        for m, preset in enumerate(presets):
            task = Task(name, preset, dx, runs.t_end, runs.max_steps)
            outcome = outcomes.get(task)
            path = Path(campaign_dir) / task.archive
            rows = [Row(k, math.nan, math.nan, gated=True) for k in metrics]
            if outcome is not None:
                status[m, r], seconds[m, r] = outcome.status, outcome.wall_seconds
            if path.is_file():
                archives[m, r] = str(task.archive)
                record = RunRecord.read(path)
                status[m, r], seconds[m, r], steps[m, r] = record.status, record.wall_seconds, len(record.times)
                if record.complete:
                    rows = spec.rows(record, refs, preset, profile)
            by_preset[preset] = {}
            for row in rows:
                k = metrics.index(row.metric)
                simulated[k, m, r], reference[k, m, r], gated[k, m, r] = row.simulated, row.reference, row.gated
                by_preset[preset][row.metric] = row.simulated
        if spec.ranked is not None:
            for preset, metric, value, expected in spec.ranked(by_preset):
                k, m = metrics.index(metric), presets.index(preset)
                simulated[k, m, r], reference[k, m, r], gated[k, m, r] = value, expected, 1
    check = np.full(shape, REPORTED, dtype=np.int8)
    for k, metric in enumerate(metrics):
        for index in np.ndindex(shape[1:]):
            check[(k, *index)] = check_of(spec.rules[metric], simulated[(k, *index)], reference[(k, *index)])
    coords = {"metric": metrics, "preset": list(presets), "resolution": np.array(runs.resolutions, dtype=np.float64)}
    dims = ("metric", "preset", "resolution")
    history = spec.history
    depth = history.depth if history.depth is not None else max(shape.bounds()[3] for shape in case.fluid)
    ds = xr.Dataset({
        "simulated": (dims, simulated),
        "reference": (dims, reference),
        "error": (dims, simulated - reference, {"long_name": "simulated - reference"}),
        "check": (dims, check, {"flag_values": np.array([NO_REFERENCE, REPORTED, MISSED, MET], dtype=np.int8),
                                "flag_meanings": CHECK_MEANINGS}),
        "gated": (dims, gated, {"long_name": "1: a target an issue states; mpsval vv --strict fails unless met"}),
        "rule": ("metric", [spec.rules[k].text for k in metrics]),
        "unit": ("metric", [spec.rules[k].unit for k in metrics]),
        "reference_source": ("metric", [spec.rules[k].source for k in metrics]),
        "wall_seconds": (("preset", "resolution"), seconds),
        "steps": (("preset", "resolution"), steps),
        "status": (("preset", "resolution"), status.astype(str)),
        "task_archive": (("preset", "resolution"), archives.astype(str),
                         {"long_name": "the run's archive, relative to the campaign directory"}),
    }, coords=coords, attrs={"case": name, "note": spec.note, "t_end": runs.t_end, "profile": profile,
                             "reference_status": experiment.attrs.get("status", ""),
                             "resolution_units": "m (particle spacing l0)",
                             "history_gauges": " ".join(history.gauges),
                             "pressure_scale": case.rho * GRAVITY * depth,
                             "pressure_label": f"p/(rho g H), H = {depth:g} m",
                             "time_scale": history.time_scale, "time_label": history.time_label,
                             "snapshot_instants": " ".join(f"{t:g}" for t in history.instants),
                             **{f"overlay_{g}": _variable_name(g) for g in history.gauges
                                if history.overlay and f"{_variable_name(g)}_x" in experiment}})
    ds.resolution.attrs["units"] = "m"
    groups = {f"validation/{name}": ds, f"experiment/{name}": experiment}
    if spec.gci_metrics and len(runs.resolutions) >= 3:
        groups[f"solution_verification/{name}"] = solution_verification(ds, spec.gci_metrics)
    return groups


def solution_verification(ds: xr.Dataset, quantities: tuple[str, ...]) -> xr.Dataset:
    """The three-grid study (mpsval.vv.gci) of ``quantities`` for each preset, on the three finest
    resolutions of a ``validation/<case>`` group; a quantity missing on one of them gives NaNs."""
    finest = np.sort(ds.resolution.values)[:3]
    h = tuple(float(v) for v in finest)
    per_preset = []
    for preset in ds.preset.values:
        results = {q: gci.grid_convergence_index(h, tuple(float(ds.simulated.sel(metric=q, preset=preset,
                                                                                 resolution=v)) for v in finest))
                   for q in quantities}
        per_preset.append(gci.solution_verification_dataset(results, {q: str(ds.unit.sel(metric=q).item())
                                                                      for q in quantities}, str(ds.attrs["case"])))
    out = xr.concat(per_preset, dim=xr.DataArray(list(ds.preset.values), dims="preset", name="preset"),
                    data_vars="all", coords="minimal", compat="override")
    out["quantity_units"] = per_preset[0]["quantity_units"]
    return out


def run_all(cases: dict[str, CaseRuns], presets: tuple[str, ...], profile: str, data_dir: Path | None,
            campaign_dir: Path, log: Callable[[str], None] = print) -> dict[str, xr.Dataset]:
    groups: dict[str, xr.Dataset] = {}
    for name, runs in cases.items():
        groups.update(run_case(name, runs, presets, profile, data_dir, campaign_dir, log))
    return groups


def strict_failures(validation: dict[str, xr.Dataset]) -> list[str]:
    """Gated rows that are not met (missed, or no reference series), as one line each."""
    lines = []
    for name, ds in validation.items():
        bad = (ds.gated == 1) & (ds.check != MET)
        for k, m, r in zip(*np.nonzero(bad.values), strict=True):
            lines.append(f"{name}: {ds.metric.values[k]} {ds.preset.values[m]} dx = {ds.resolution.values[r]:g}: "
                         f"simulated {ds.simulated.values[k, m, r]:.4g}, reference {ds.reference.values[k, m, r]:.4g} "
                         f"({CHECK_MEANINGS.split()[int(ds.check.values[k, m, r]) + 2]})")
    return lines
