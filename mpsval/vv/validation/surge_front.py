"""The surge front of a collapsing water column of aspect ratio n^2 = 2: the front position against
the band of the experiments of Martin & Moyce (1952) and Koshizuka & Oka (1996) in Martin & Moyce's
variables T = t sqrt(2g/L), Z = x_front/L.
"""

from __future__ import annotations

import math

import numpy as np

from mpsval.cases import Case
from mpsval.vv import reference_data as ref
from mpsval.vv.tasks import RunRecord
from mpsval.vv.validation.events import first_crossing
from mpsval.vv.validation.spec import (
    AT_MOST_REFERENCE,
    GRAVITY,
    CaseSpec,
    History,
    Row,
    Rule,
    experiment_dataset,
    fluid_indices,
    read_reference,
)

SURGE_Z_MAX = 3.0


def _rules() -> dict[str, Rule]:
    src = "Martin & Moyce 1952 (a = 1.125 in, 2.25 in) and Koshizuka & Oka 1996 (two digitisations), ../shared/data"
    band = ("at every experimental T with Z <= 3 (T = t sqrt(2g/L), Z = x_front/L, x_front = leading fluid particle "
            "centre + l0/2): distance of the simulated Z outside the band [lowest experiment - l0/L, highest "
            "experiment + l0/L] (the front is resolved to one spacing)")
    return {
        "front_band_excess": Rule("x/L", band + "; target 0 (within the scatter of the experiments up to x/L = 3, "
                                  "every preset)", src, AT_MOST_REFERENCE),
        "front_excess_over_highest": Rule("x/L", "max over the same times of Z - highest experiment, no margin; "
                                          "reported", src),
        "front_T_at_3": Rule("t sqrt(2g/L)", "T at which the simulated front reaches Z = 3, against the mean T of "
                             "the experiments there; reported", src),
    }


def _experiment(directory):
    series, missing = read_reference(directory, ref.surge_front)
    if series is None:
        return None, missing
    wrapped = {s.name: ref.ReferenceSeries(s.name, {"source": s.source, "experiment": str(s.experiment)},
                                           ("T", "Z"), ("t sqrt(2g/L)", "x/L"), s.T, s.Z) for s in series}
    return series, experiment_dataset(wrapped, "surge front of a collapsing column, n^2 = 2, in Martin & Moyce's "
                                       "variables; the Koshizuka & Oka MPS series is a computation (not in the band)")


def _column_width(case: Case) -> float:
    """L, the width of the column at the start (m)."""
    x0, _, x1, _ = case.fluid[0].bounds()
    return x1 - x0


def _measure(case: Case, dx: float):
    width = _column_width(case)
    return lambda sim: (sim.time * math.sqrt(2.0 * GRAVITY / width),
                        (sim.particles.pos[fluid_indices(sim), 0].max() + 0.5 * dx) / width)


def _rows(record: RunRecord, series, preset: str, profile: str) -> list[Row]:
    width = _column_width(record.case)
    samples = record.samples.reshape(-1, 2)  # rows (T, Z), see _measure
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


SPEC = CaseSpec("surge-front", _rules(), _measure, _rows, _experiment, History((), None, instants=(0.1, 0.2, 0.3, 0.4)),
                note="column L x 2L (n^2 = 2), L = 0.146 m")
