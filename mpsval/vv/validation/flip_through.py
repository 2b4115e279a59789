"""The flip-through of Hattori et al. (1994) in a designed flume: the wall pressures P1-P6 at the
instant of the largest one, where on the wall it occurs against the still-water level, the wave
that strikes the wall and the air it traps, in Hattori's normalisation p* = p/(rho g H_F),
t* = t C_s/H_F.
"""

from __future__ import annotations

import math

import numpy as np

from mpsval.cases import Case
from mpsval.vv import metrics
from mpsval.vv import reference_data as ref
from mpsval.vv.metrics import SMOOTHING
from mpsval.vv.tasks import RunRecord
from mpsval.vv.validation.events import first_crossing, hf_rms, step_noise
from mpsval.vv.validation.spec import GRAVITY, CaseSpec, History, Row, Rule, experiment_dataset, fluid_indices, within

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
#: |z_max - SWL| / H_F at most: the maximum flip-through pressure lies within H_F/2 of the still-water
#: level (Cooker & Peregrine 1992 via the seed, Section 4.2)
FT_TARGET = 0.5
FT_PEAK = "the instant of the largest raw p* over all wall gauges (P1-P6)"
FT_SRC = "Hattori et al. 1994 via the seed, Section 4.2 (mpsval/vv/data/hattori_flip_through.csv)"


def _rules() -> dict[str, Rule]:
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
        "the still-water level, Cooker & Peregrine 1992 via the seed), gated for every preset", FT_SRC,
        within(FT_TARGET))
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
                                  f"{FT_NOISE_AFTER[1]} s after its maximum over its mean",
                                  "no reference series")
    rules["P3_hf_rms"] = Rule("p/(rho g H_F)", f"RMS of p* at P3 minus its centred 10 ms average over "
                              f"{FT_NOISE_AFTER[0]}-{FT_NOISE_AFTER[1]} s after its maximum",
                              "no reference series")
    return rules


def _experiment(directory):
    facts = {"hattori_flip_through": ref.shipped("hattori_flip_through")}
    return facts, experiment_dataset(facts, "the facts the seed quotes from Hattori et al. (1994): P3 at the "
                                      "still-water level 0.125 m above the bed, its peak at t* = 200; no digitised "
                                      "series")


def _measure(case: Case, dx: float):
    wall = next(g.position[0] for g in case.gauges if g.name == FT_P3)
    box = (wall - FT_AIR_BOX[0], 0.0, wall, FT_AIR_BOX[1])

    def measure(sim):
        fluid = fluid_indices(sim)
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
    :func:`_measure` (rows: t in s, highest surface in the crest strip in m, water level at the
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


def _rows(record: RunRecord, facts, preset: str, profile: str) -> list[Row]:
    case = record.case
    z = {g.name: g.position[1] for g in case.gauges}
    p = np.stack([record.probe(g) for g in FT_GAUGES], axis=1)
    return flip_through_rows(record.times, p, [z[g] for g in FT_GAUGES], record.samples, case.rho)


SPEC = CaseSpec(
    "flip-through-hattori", _rules(), _measure, _rows, _experiment,
    History(FT_GAUGES, FT_H_F, FT_C_S / FT_H_F, "t C_s/H_F", instants=(1.1, 1.2, 1.25, 1.3)),
    note="a DESIGNED flume (the seed gives no flume, slope or wave): still water 0.125 m deep on a flat bed, a "
         "piston that pulls back (a trough) then pushes (a crest), the wall where the crest's front arrives "
         "vertical as the trough rises up it; the seed's Hattori facts normalise p* and t*")
