"""The Hu & Kashiwagi (2004) dam break with impact: the first and second pressure peaks at gauge A on
the impacted wall against the instants the seed paper quotes (experiment and the paper's own
results per preset), and the pressure noise at A with its rank among the presets.
"""

from __future__ import annotations

import math

import numpy as np

from mpsval.vv import reference_data as ref
from mpsval.vv.metrics import SMOOTHING, smoothed
from mpsval.vv.tasks import RunRecord
from mpsval.vv.validation.events import duration_above_half, first_crossing, hf_rms, peak, step_noise
from mpsval.vv.validation.spec import EQUAL, GRAVITY, CaseSpec, History, Row, Rule, experiment_dataset, within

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
                               "cmps-hs in the full profile (the paper's method, at resolutions down to the paper's "
                               "dx = 4 mm)", "Hu & Kashiwagi 2004 via the seed: 0.348 s", within(0.006)),
    "first_peak_instant_vs_paper": Rule("s", HK_PEAK_RULE + "; against the paper's own result for the same preset "
                                        "(cmps-hs 0.342, cmps 0.338, mps 0.328 s); reported",
                                        "Gotoh & Khayyer 2008, Section 4.1 (mpsval/vv/data)"),
    "first_peak_magnitude": Rule("p/(rho g H)", HK_PEAK_RULE + "; value", "no reference series"),
    "first_peak_duration": Rule("s", "full width at half maximum of the smoothed first peak", "no reference series"),
    "second_peak_instant": Rule("s", f"maximum of {HK_SMOOTH} within {HK_SECOND_WINDOW[0]}-{HK_SECOND_WINDOW[1]} s; "
                                "reported (an open question: independent WCSPH runs of this reconstruction show no "
                                "distinct second peak near 0.75 s, mpsval/cases/dam-break-hu-kashiwagi/README.md)",
                                "Hu & Kashiwagi 2004 via the seed: 0.750 s"),
    "second_peak_instant_vs_paper": Rule("s", "as second_peak_instant, against the paper's CMPS-HS 0.754 s; reported",
                                         "Gotoh & Khayyer 2008 CMPS-HS"),
    "second_peak_magnitude": Rule("p/(rho g H)", "value of that maximum", "no reference series"),
    "step_noise": Rule("1", f"std of step-to-step differences of p/(rho g H) at A over {HK_NOISE_WINDOW[0]}-"
                       f"{HK_NOISE_WINDOW[1]} s over its mean", "no reference series"),
    "hf_rms": Rule("p/(rho g H)", f"RMS of p/(rho g H) at A minus its centred 10 ms average over "
                   f"{HK_NOISE_WINDOW[0]}-{HK_NOISE_WINDOW[1]} s", "no reference series"),
    "hf_rms_rank": Rule("rank", "rank of hf_rms among mps, cmps, cmps-hs at the same resolution (1 = quietest); "
                        "target: the paper's order MPS > CMPS > CMPS-HS", "Gotoh & Khayyer 2008 Fig. 3",
                        EQUAL),
    "step_noise_rank": Rule("rank", "rank of step_noise among mps, cmps, cmps-hs (1 = quietest); target the paper's "
                            "order", "Gotoh & Khayyer 2008 Fig. 3", EQUAL),
}


def _experiment(directory):
    facts = {n: ref.shipped(n) for n in ("hu_kashiwagi_experiment", *HK_PAPER.values())}
    return facts, experiment_dataset(facts, "reference facts quoted by the seed paper (shipped in mpsval/vv/data); "
                                      "no digitised series of Hu & Kashiwagi (2004) is available")


def _rows(record: RunRecord, facts: dict, preset: str, profile: str) -> list[Row]:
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


def rank_rows(by_preset: dict[str, dict[str, float]], metric: str, rank_metric: str) -> list:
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


def _ranked(by_preset):
    return rank_rows(by_preset, "hf_rms", "hf_rms_rank") + rank_rows(by_preset, "step_noise", "step_noise_rank")


SPEC = CaseSpec(
    "dam-break-hu-kashiwagi", HK_RULES, lambda case, dx: None, _rows, _experiment,
    History(("A",), HK_H, instants=(0.2, 0.34, 0.5, 0.75)),
    _ranked,
    note="a RECONSTRUCTION (tank 1.18 m, column 0.68 x 0.12 m, gauge A 0.01 m up the right wall; "
         "mpsval/cases/dam-break-hu-kashiwagi/README.md), not checked against the primary source; references are "
         "the instants the seed paper quotes",
    gci_metrics=("first_peak_instant", "first_peak_magnitude"))
