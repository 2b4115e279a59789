"""What a validation case declares: its metric rules and targets, the rows it computes, what the
report plots of it, and the ``/experiment/<case>`` dataset of the reference series it uses.

Every case module (:mod:`.hu_kashiwagi`, :mod:`.lobovsky`, :mod:`.surge_front`,
:mod:`.hydrostatic`, :mod:`.flip_through`, :mod:`.standing_wave`, :mod:`.kleefsman`) builds one :class:`CaseSpec` from these
parts (:mod:`.hydrostatic` two: the 2-D and the 3-D tank);
:mod:`.rows` turns the specs' rows into the archive groups.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from mpsval.cases import Case
from mpsval.method.probes import water_levels
from mpsval.vv import reference_data as ref

GRAVITY = 9.81
#: check flag values of a metric row
NO_REFERENCE, REPORTED, MISSED, MET = -2, -1, 0, 1
CHECK_MEANINGS = "no_reference_series reported missed met"


# --- metric rows ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Target:
    """An acceptance target as the closed interval ``band(r)`` of the simulated values that meet it,
    r the reference: the check and the report's drawing of the band are the same interval."""

    band: Callable[[float], tuple[float, float]]

    def __call__(self, simulated: float, reference: float) -> bool:
        low, high = self.band(reference)
        return low <= simulated <= high


@dataclass(frozen=True)
class Rule:
    """A metric's definition: unit, rule text, where the reference comes from, and its target
    (None for a reported metric)."""

    unit: str
    text: str
    source: str
    target: Target | None = None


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


def band_of(rule: Rule, reference: float) -> tuple[float, float]:
    """The acceptance band of a row: NaNs for a metric without a target or a row without a
    reference, ±inf for a side without a bound."""
    if rule.target is None or not math.isfinite(reference):
        return math.nan, math.nan
    return rule.target.band(reference)


def within(tolerance: float) -> Target:
    """|simulated - reference| <= tolerance."""
    return Target(lambda r: (r - tolerance, r + tolerance))


def within_fraction(fraction: float) -> Target:
    """|simulated - reference| <= fraction |reference|."""
    return Target(lambda r: (r - fraction * abs(r), r + fraction * abs(r)))


def at_most(bound: float) -> Target:
    """simulated <= bound, whatever the reference."""
    return Target(lambda r: (-math.inf, bound))


def at_least(bound: float) -> Target:
    """simulated >= bound, whatever the reference."""
    return Target(lambda r: (bound, math.inf))


#: simulated <= reference
AT_MOST_REFERENCE = Target(lambda r: (-math.inf, r))
#: simulated == reference (a rank)
EQUAL = Target(lambda r: (r, r))


# --- the cases ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class History:
    """What the report plots of a case: the pressure history at ``gauges`` as p/(rho g depth)
    (depth None: the top of the case's fluid) against t * time_scale, with the experiment's series
    of the same name overlaid when ``overlay``, particle snapshots at ``instants`` (of a 3-D run: the slab
    |y - slice_y| < l0 when ``slice_y`` is given, else every particle projected on the x-z plane), the
    case's samples, column by column, where it names them in ``samples``, and the water levels of the
    ``levels`` gauges (the samples' columns after the time, mpsval.vv.validation.spec.level_sampler)
    against the experiment's series of the same name."""

    gauges: tuple[str, ...]
    depth: float | None
    time_scale: float = 1.0
    time_label: str = "t (s)"
    overlay: bool = False
    #: the key instants (s) at which the report shows snapshots (the nearest ones the run kept)
    instants: tuple[float, ...] = ()
    #: the names of the columns of the case's samples (the task archive's ``sample``), when the report
    #: draws them
    samples: tuple[str, ...] = ()
    #: the water-level gauges whose levels the case's samples hold, after the time
    levels: tuple[str, ...] = ()
    #: the y of the x-z slab a 3-D run's snapshots show (None: the projection of every particle)
    slice_y: float | None = None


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
    #: metrics of the three-grid study (mpsval.vv.gci), when the profile runs three resolutions or more
    gci_metrics: tuple[str, ...] = ()


def fluid_indices(sim) -> np.ndarray:
    """The particles of ``sim`` that are fluid still in the flow."""
    return np.flatnonzero(~sim.inactive)


def level_sampler(lines: np.ndarray, dx: float, interval: float) -> Callable:
    """A measure function (CaseSpec.measure's result): at the first step at or after each multiple of
    ``interval`` (s), the row (t, the water level at each vertical line of ``lines``), the rule of
    :func:`mpsval.method.probes.water_levels` at spacing ``dx``; None at the other steps."""
    state = {"next": 0.0}

    def measure(sim):
        if sim.time + 1e-12 < state["next"]:
            return None
        state["next"] += interval * (1 + math.floor((sim.time - state["next"]) / interval))
        return sim.time, water_levels(lines, sim.particles.pos[fluid_indices(sim)], dx)
    return measure


#: the empty height, in l0, that breaks a fluid column (connected_levels): more than one particle's diameter
#: with no particle centre in it, so an empty layer and not the spacing of a disordered column
COLUMN_GAP = 2.0


def connected_levels(lines: np.ndarray, fluid_pos: np.ndarray, l0: float, bed: float = 0.0) -> np.ndarray:
    """Per vertical line, its horizontal position (x) or (x, y) a row of ``lines``: the top z + l0/2 of
    the fluid column standing on the bed z = ``bed`` within horizontal distance l0 of the line; 0 where
    there is none. The fluid particles (``fluid_pos``, rows (x, z) or (x, y, z)) within l0 of the line,
    ordered by height, form the column up to the first gap of more than COLUMN_GAP l0 between
    consecutive ones, and the lowest must be within COLUMN_GAP l0 of the bed. Water thrown up and
    separated from the column is not level here, as it is not for a wave probe reading the wetted length
    of the water standing at it; :func:`mpsval.method.probes.water_levels` reads the highest particle."""
    lines = np.asarray(lines, dtype=np.float64).reshape(-1, fluid_pos.shape[1] - 1)
    gap = COLUMN_GAP * l0
    levels = np.zeros(len(lines))
    for k, line in enumerate(lines):
        heights = np.sort(fluid_pos[((fluid_pos[:, :-1] - line) ** 2).sum(axis=1) <= l0 * l0, -1])
        if heights.size == 0 or heights[0] - bed > gap:
            continue
        breaks = np.flatnonzero(np.diff(heights) > gap)
        levels[k] = (heights[breaks[0]] if breaks.size else heights[-1]) + 0.5 * l0
    return levels


# --- experiment datasets ------------------------------------------------------------------------------

def variable_name(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_")


def experiment_dataset(series: dict[str, ref.ReferenceSeries], summary: str) -> xr.Dataset:
    """One pair of variables per series (``<name>_x``, ``<name>_y`` over ``<name>_sample``), with
    the series' header lines as attributes."""
    data = {}
    for key, s in series.items():
        name = variable_name(key)
        attrs = {k: str(v) for k, v in s.meta.items()}
        attrs["file"] = str(s.path)
        data[f"{name}_x"] = (f"{name}_sample", s.x, {"long_name": s.names[0], "units": s.units[0], **attrs})
        data[f"{name}_y"] = (f"{name}_sample", s.y, {"long_name": s.names[1], "units": s.units[1], **attrs})
    return xr.Dataset(data, attrs={"summary": summary, "status": "reference series present"})


def missing_dataset(reason: str) -> xr.Dataset:
    return xr.Dataset(attrs={"status": "no reference series", "reason": reason})


def read_reference(directory: Path | None, read: Callable[[Path], object]) -> tuple[object, xr.Dataset | None]:
    """(``read(directory)``, None), or (None, the dataset that says why there is no reference
    series) when there is no data directory or its series cannot be read."""
    if directory is None:
        return None, missing_dataset("no reference series: no data directory (--data-dir / $MPSVAL_DATA)")
    try:
        return read(directory), None
    except (FileNotFoundError, OSError, ValueError) as error:
        return None, missing_dataset(f"no reference series: {error}")
