"""The standing wave of mode 1 in a tank: the frequency, the amplitude kept and the energy budget
against linear theory (:mod:`mpsval.vv.standing_wave`).

At every output the run records (t, A, A_surface, KE, PE - PE(0)): the mode amplitude (the fluid's
first cosine moment), the projection of the columns' highest particles (a check of A), and the
kinetic and potential energies of the fluid particles. A(0), PE(0) and the initial wave energy
E0 = PE(0) - PE_flat are those of the initial lattice, which the case builder gives again.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from mpsval.cases import Case, build
from mpsval.cases.builtin import builtin_case
from mpsval.cases.geometry import CosineSurface
from mpsval.kernels.constants import KIND_FLUID
from mpsval.method.energy import kinetic_energy
from mpsval.method.schedule import OutputSchedule
from mpsval.vv import standing_wave as sw
from mpsval.vv.tasks import RunRecord
from mpsval.vv.validation.spec import CaseSpec, History, Row, Rule, at_least, at_most, fluid_indices, within

#: the acceptance targets of the project's clean-start work: "frequency within 2 %",
#: "amplitude >= 0.9" (over four periods), "energy within 10 %" (at every output)
FREQUENCY_TOLERANCE = 0.02
AMPLITUDE_KEPT_FLOOR = 0.9
ENERGY_TOLERANCE = 0.10
#: the amplitude kept is stated over this many linear periods, whatever the run's length
PERIODS_KEPT = 4
#: columns of one output sample, see _measure
SAMPLE_COLUMNS = ("time", "mode_amplitude", "surface_projection", "kinetic_energy", "potential_change")
#: the fewest outputs a fit of five parameters is given
MIN_SAMPLES = 10


def theory(case: Case) -> sw.StandingWave:
    """Linear theory of the case's cosine-surface fluid in its tank."""
    surface = case.fluid[0]
    if (not isinstance(surface, CosineSurface) or case.tank is None
            or (surface.x0, surface.x1) != (0.0, case.tank.width)):
        raise ValueError(f"case {case.name!r} is no standing wave: it needs a tank and a cosine-surface fluid "
                         "from wall to wall")
    length = surface.x1 - surface.x0
    return sw.StandingWave(length=length, depth=surface.level - surface.z0, amplitude=surface.amplitude,
                           gravity=-case.gravity[1], rho=case.rho, mode=round(2.0 * length / surface.wavelength))


def initial_fluid(case: Case, dx: float) -> np.ndarray:
    """Positions (n, 2) of the fluid particles the run starts from (the wall layers do not change them)."""
    particles = build(case, dx, layers=2)
    return particles.pos[particles.kind == KIND_FLUID]


def initial_values(case: Case, dx: float) -> tuple[float, float, float]:
    """(A(0), PE(0), E0 = PE(0) - PE_flat) of the initial particles."""
    wave, pos = theory(case), initial_fluid(case, dx)
    mass = case.rho * dx**2
    potential = sw.potential_energy(pos[:, 1], mass, wave.gravity)
    flat = sw.flat_potential_energy(len(pos), wave.length, dx, mass, wave.gravity)
    return sw.mode_amplitude(pos[:, 0], wave.wavenumber, wave.length, dx), potential, potential - flat


def _rules(wave: sw.StandingWave) -> dict[str, Rule]:
    src = "linear theory: omega^2 = g k tanh(k h), eta = a cos(k x) cos(omega t), E = rho g a^2 L/4"
    fit = ("least-squares fit of A0 exp(-delta t) cos(omega t + phi) + c to the mode amplitude A(t) "
           "(the fluid's first cosine moment) at every output")
    kept = f"{PERIODS_KEPT} linear periods ({PERIODS_KEPT * wave.period:.4g} s)"
    return {
        "frequency_error": Rule("1", f"(omega - omega_linear)/omega_linear, omega from the {fit}; target within "
                                f"{FREQUENCY_TOLERANCE:.0%} (the clean-start target 'frequency within 2 %'; linear "
                                "theory is exact to 0.06 % here)", src,
                                within(FREQUENCY_TOLERANCE)),
        "frequency": Rule("rad/s", "omega of the fit against omega_linear; reported", src),
        "amplitude_kept": Rule("1", f"exp(-delta x {kept}), delta from the same fit (extrapolated when the run is "
                               f"shorter); target >= {AMPLITUDE_KEPT_FLOOR:g} (the clean-start target "
                               "'amplitude >= 0.9')", src, at_least(AMPLITUDE_KEPT_FLOOR)),
        "envelope_kept": Rule("1", "|A| at the last crest or trough of the run over A(0); reported", src),
        "energy_error_max": Rule("1", "max over the outputs of |(KE + PE - PE_flat)/E0 - 1|, E0 = PE(0) - PE_flat "
                                 "the initial wave energy of the particles, PE_flat that of the flat lattice of the "
                                 f"same particles; target <= {ENERGY_TOLERANCE:g} (the clean-start target 'energy "
                                 "within 10 %')", src, at_most(ENERGY_TOLERANCE)),
        "initial_amplitude": Rule("m", "A(0) of the initial staircase of particles against a; reported", src),
        "initial_energy": Rule("J/m", "E0 = PE(0) - PE_flat against rho g a^2 L/4; reported", src),
        "surface_projection_difference": Rule("1", "max over the outputs of |A_surface - A|/A(0), A_surface the "
                                              "projection of the columns' highest particles; reported", src),
    }


def _experiment(directory):
    return {}, xr.Dataset(attrs={"reference": "analytical: linear theory of a standing wave (mpsval.vv.standing_wave); "
                                 "no measured series", "status": "analytical"})


def _measure(case: Case, dx: float):
    wave = theory(case)
    mass = case.rho * dx**2
    potential_start = initial_values(case, dx)[1]
    schedule = OutputSchedule(case.output_interval)

    def measure(sim):
        if not schedule.due(sim):
            return None
        fluid = fluid_indices(sim)
        pos, vel = sim.particles.pos[fluid], sim.particles.vel[fluid]
        return (sim.time, sw.mode_amplitude(pos[:, 0], wave.wavenumber, wave.length, dx),
                sw.surface_projection(pos, wave.wavenumber, wave.length, dx), kinetic_energy(vel, mass),
                sw.potential_energy(pos[:, 1], mass, wave.gravity) - potential_start)
    return measure


def _rows(record: RunRecord, refs, preset: str, profile: str) -> list[Row]:
    case = record.case
    wave = theory(case)
    amplitude_start, _, energy_start = initial_values(case, record.dx)
    t, amplitude, surface, kinetic, potential = record.samples.reshape(-1, len(SAMPLE_COLUMNS)).T
    nan = math.nan
    rows = [Row("initial_amplitude", amplitude_start, wave.amplitude),
            Row("initial_energy", energy_start, wave.wave_energy)]
    if t.size < MIN_SAMPLES:
        return rows + [Row(metric, nan, 0.0, gated=metric in ("frequency_error", "amplitude_kept", "energy_error_max"))
                       for metric in ("frequency_error", "frequency", "amplitude_kept", "envelope_kept",
                                      "energy_error_max", "surface_projection_difference")]
    series_t, series = np.concatenate([[0.0], t]), np.concatenate([[amplitude_start], amplitude])
    fit = sw.fit_damped_cosine(series_t, series, wave.omega)
    return rows + [
        Row("frequency_error", fit.omega / wave.omega - 1.0, 0.0, gated=True),
        Row("frequency", fit.omega, wave.omega),
        Row("amplitude_kept", fit.kept(PERIODS_KEPT * wave.period), 1.0, gated=True),
        Row("envelope_kept", sw.last_extremum(series) / amplitude_start, 1.0),
        Row("energy_error_max", sw.worst_energy_error(kinetic, potential, energy_start), 0.0, gated=True),
        Row("surface_projection_difference", float(np.max(np.abs(surface - amplitude))) / amplitude_start, 0.0),
    ]


def _spec() -> CaseSpec:
    wave = theory(builtin_case("standing-wave"))
    period = wave.period
    return CaseSpec("standing-wave", _rules(wave), _measure, _rows, _experiment,
                    History(("bed",), wave.depth, time_scale=1.0 / period, time_label="t/T",
                            instants=(0.0, 0.5 * period, 2.0 * period, 4.0 * period), samples=SAMPLE_COLUMNS),
                    note=f"standing wave, mode 1, L = {wave.length:g} m, h = {wave.depth:g} m, a = {wave.amplitude:g} m, "
                         f"T = {period:.4f} s (linear theory)",
                    gci_metrics=("frequency_error", "amplitude_kept"))


SPEC = _spec()
