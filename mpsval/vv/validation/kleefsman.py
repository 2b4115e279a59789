"""SPHERIC Test 2, the dam break striking a box of Kleefsman et al. (2005), in 3-D: impact instants, smoothed
peaks and post-impact means at P1 and P3 on the box's impacted face against the SPHERIC pressure series, and
the water levels at H1-H4 against the level series (one file, one time axis whose origin is the release:
:func:`mpsval.vv.reference_data.kleefsman_time_origin`).

The rules are fixed before any comparison and the same for every preset and resolution; nothing is tuned
on the experiment. The targets of P1 and of H2 and H4 are the case's acceptance targets
(mpsval/cases/dam-break-kleefsman/README.md); the others are reported.
"""

from __future__ import annotations

import math

import numpy as np

from mpsval.cases import Case
from mpsval.vv import reference_data as ref
from mpsval.vv.metrics import SMOOTHING, smoothed
from mpsval.vv.tasks import RunRecord
from mpsval.vv.validation.events import first_crossing, largest, rms_difference, window_mean
from mpsval.vv.validation.spec import (
    COLUMN_GAP,
    GRAVITY,
    CaseSpec,
    History,
    Row,
    Rule,
    at_most,
    connected_levels,
    experiment_dataset,
    level_sampler,
    read_reference,
    within_fraction,
)

#: the column height H, m (mpsval/cases/dam-break-kleefsman)
KL_H = 0.55
#: the sensors with rows; P1 gated
KL_SENSORS = ("P1", "P3")
#: the impact instant: the first t at which p exceeds this fraction of rho g H (540 Pa)
KL_IMPACT = ref.KLEEFSMAN_IMPACT
KL_IMPACT_TOLERANCE = 0.02        # of the experiment's instant
KL_PEAK_TOLERANCE = 0.25          # of the experiment's smoothed peak
KL_MEAN_WINDOW = 1.0              # s after each series' own impact instant
KL_MEAN_TOLERANCE = 0.15          # of the experiment's mean
KL_LEVEL_WINDOW = (0.05, 1.95)    # s: from the first samples after release to short of the campaign's end, 2 s
KL_LEVEL_BOUND = 0.1 * KL_H       # m, the RMS level error's bound at H2 and H4
KL_LEVEL_GATED = ("H2", "H4")
KL_LEVEL_SAMPLE = 0.001           # s, about the experiment's 1.0 ms sampling
KL_SMOOTH = f"{SMOOTHING * 1000:g} ms centred moving average"
KL_SOURCE = "Kleefsman et al. 2005, SPHERIC Test 2 distribution (one run, 1 kHz), via TNL-SPH"
KL_TARGET_SOURCE = "the case's acceptance targets, mpsval/cases/dam-break-kleefsman/README.md"


def _rules() -> dict[str, Rule]:
    rules = {}
    for s in KL_SENSORS:
        gated = s == "P1"
        target = f"; target within {{:g}} % of the experiment's ({KL_TARGET_SOURCE})" if gated else "; reported"
        rules[f"{s}_impact_instant"] = Rule(
            "s", f"first t at which the raw p exceeds {KL_IMPACT:g} rho g H (H = {KL_H:g} m, {KL_IMPACT * 1000 * GRAVITY * KL_H:.0f} Pa)"
            + target.format(100 * KL_IMPACT_TOLERANCE), KL_SOURCE,
            within_fraction(KL_IMPACT_TOLERANCE) if gated else None)
        rules[f"{s}_smoothed_peak"] = Rule(
            "Pa", f"maximum of the {KL_SMOOTH} of p (the raw peaks of a single run and of MPS pressures scatter)"
            + target.format(100 * KL_PEAK_TOLERANCE), KL_SOURCE, within_fraction(KL_PEAK_TOLERANCE) if gated else None)
        rules[f"{s}_mean_after_impact"] = Rule(
            "Pa", f"mean p over [impact, impact + {KL_MEAN_WINDOW:g} s], each series from its own impact instant"
            + target.format(100 * KL_MEAN_TOLERANCE), KL_SOURCE, within_fraction(KL_MEAN_TOLERANCE) if gated else None)
    for g in ref.KLEEFSMAN_LEVEL_GAUGES:
        gated = g in KL_LEVEL_GATED
        rules[f"{g}_level_rms_error"] = Rule(
            "m", f"RMS of simulated - experimental level over t = {KL_LEVEL_WINDOW[0]:g}-{KL_LEVEL_WINDOW[1]:g} s at the "
            "experiment's samples; simulated level = highest fluid particle top (z + l0/2) within l0 of the gauge's "
            f"vertical line, 0 when none, sampled every {KL_LEVEL_SAMPLE * 1000:g} ms"
            + (f"; target <= 0.1 H = {KL_LEVEL_BOUND:g} m ({KL_TARGET_SOURCE})" if gated else "; reported"),
            KL_SOURCE + ("; the file's H1 and H3 columns swapped back (see the case README)" if g in ("H1", "H3") else ""),
            at_most(KL_LEVEL_BOUND) if gated else None)
        rules[f"{g}_level_rms_error_connected"] = Rule(
            "m", f"the RMS level error above with the level read from the run's snapshots (every output interval, "
            f"interpolated linearly) as the top of the fluid column standing on the bed within l0 of the line, "
            f"broken at the first empty height of more than {COLUMN_GAP:g} l0 "
            "(mpsval.vv.validation.spec.connected_levels): water thrown up and separated from the column, which "
            "the gated rule reads as level, left out; a diagnostic of that rule, reported", KL_SOURCE)
    for g in ("H1", "H2", "H3"):
        rules[f"{g}_wet_instant"] = Rule(
            "s", f"first t at which the level exceeds {ref.KLEEFSMAN_WET_LEVEL * 1000:g} mm (the front's arrival); "
            "reported", KL_SOURCE)
    return rules


def _read_series(directory):
    return ref.kleefsman_pressure(directory), ref.kleefsman_water_levels(directory), ref.kleefsman_time_origin(directory)


def _experiment(directory):
    loaded, missing = read_reference(directory, _read_series)
    if loaded is None:
        return None, missing
    pressure, levels, origin = loaded
    ds = experiment_dataset({**pressure, **levels}, "SPHERIC Test 2 (Kleefsman et al. 2005): pressures P1-P8 and "
                            "water levels H1-H4 of one run at 1 kHz, the SPHERIC file as redistributed by TNL-SPH, "
                            "its H1 and H3 columns swapped back")
    ds.attrs.update({f"time_origin_check_{k}": v for k, v in origin.items()})
    ds.attrs["time_origin_check"] = (
        f"H4 reads {origin['H4_at_t0']:.4f} m at t = 0 (column {origin['column_height']:g} m); the front wets H3/H2 at "
        f"{origin['wet_H3']:.3f}/{origin['wet_H2']:.3f} s and strikes the box (P1) at {origin['impact_P1']:.3f} s: "
        f"{origin['speed_gate_H3']:.2f}, {origin['speed_H3_H2']:.2f} and {origin['speed_H2_box']:.2f} m/s, all below "
        f"2 sqrt(gH) = {origin['ritter_bound']:.2f} m/s, so t = 0 is the release for pressures and levels alike; "
        "no series is shifted")
    return {"pressure": pressure, "levels": levels}, ds


def _measure(case: Case, dx: float):
    return level_sampler(np.array([g.position for g in case.level_gauges]), dx, KL_LEVEL_SAMPLE)


def _rows(record: RunRecord, refs, preset: str, profile: str) -> list[Row]:
    rho_g_h = record.case.rho * GRAVITY * KL_H
    rows = []
    pressure = refs["pressure"] if refs else {}
    t = record.times
    for s in KL_SENSORS:
        p = record.probe(s)
        e = pressure.get(s)
        t_imp = first_crossing(t, p, KL_IMPACT * rho_g_h)
        if e is not None:
            te_imp = first_crossing(e.x, e.y, KL_IMPACT * rho_g_h)
            peak_e = largest(smoothed(e.x, e.y, SMOOTHING)[1])
            mean_e = window_mean(e.x, e.y, te_imp, te_imp + KL_MEAN_WINDOW)
        else:
            te_imp = peak_e = mean_e = math.nan
        mean = window_mean(t, p, t_imp, t_imp + KL_MEAN_WINDOW) if math.isfinite(t_imp) and len(t) else math.nan
        gated = s == "P1"
        rows += [Row(f"{s}_impact_instant", t_imp, te_imp, gated=gated),
                 Row(f"{s}_smoothed_peak", largest(smoothed(t, p, SMOOTHING)[1]), peak_e, gated=gated),
                 Row(f"{s}_mean_after_impact", mean, mean_e, gated=gated)]
    lines = np.array([g.position for g in record.case.level_gauges])
    snapshots = [(time, connected_levels(lines, pos, record.dx)) for time, pos in record.fluid_snapshots()]
    snapshot_times = np.array([time for time, _ in snapshots])
    samples = record.samples  # rows (t, level at H1..H4), see _measure
    ts = samples[:, 0] if len(samples) else np.zeros(0)
    levels = refs["levels"] if refs else {}
    for k, g in enumerate(ref.KLEEFSMAN_LEVEL_GAUGES):
        h = samples[:, 1 + k] if len(samples) else np.zeros(0)
        e = levels.get(g)
        error = rms_difference(ts, h, e.x, e.y, *KL_LEVEL_WINDOW) if e is not None and len(ts) > 1 else math.nan
        rows.append(Row(f"{g}_level_rms_error", error, 0.0 if e is not None else math.nan,
                        gated=g in KL_LEVEL_GATED))
        connected = (rms_difference(snapshot_times, [levels_at[k] for _, levels_at in snapshots], e.x, e.y,
                                    *KL_LEVEL_WINDOW) if e is not None and len(snapshots) > 1 else math.nan)
        rows.append(Row(f"{g}_level_rms_error_connected", connected, 0.0 if e is not None else math.nan))
        if g != "H4":
            rows.append(Row(f"{g}_wet_instant", first_crossing(ts, h, ref.KLEEFSMAN_WET_LEVEL) if len(ts) else math.nan,
                            first_crossing(e.x, e.y, ref.KLEEFSMAN_WET_LEVEL) if e is not None else math.nan))
    return rows


SPEC = CaseSpec("dam-break-kleefsman", _rules(), _measure, _rows, _experiment,
                History(("P1", "P2", "P3", "P4"), KL_H, overlay=True, instants=(0.3, 0.45, 0.6, 1.0),
                        levels=ref.KLEEFSMAN_LEVEL_GAUGES, slice_y=0.5),
                note="SPHERIC Test 2 (Kleefsman et al. 2005), 3-D; one experimental run, so smoothed peaks and "
                     "post-impact means are compared, not raw peaks; two presets at one resolution (no GCI: three "
                     "resolutions are not affordable, see the case README)")
