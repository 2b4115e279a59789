"""The per-step series of a run, named and described once: SimulationResult.to_xarray
(mpsval.method.simulate) and the run archive's probes.nc (mpsval.io.run_archive) take their names,
long names and units from here."""

from __future__ import annotations

from mpsval.cases import SAMPLING_RULE
from mpsval.method.energy import energy_units

TIME_LONG_NAME = "simulated time since the start of the run"
#: the fluid particles each gauge averages (0: dry)
FLUID_COUNT = "n_fluid_within_radius"

#: (name, netCDF dtype, long name, units or None for a count) of the gauge readings, over (time,
#: station): the fields of mpsval.method.probes.GaugeReadings
GAUGE_SERIES = (("pressure", "f8", f"gauge pressure ({SAMPLING_RULE})", "Pa"),
                ("pressure_nearest_wall", "f8", "pressure of the wall particle nearest to the gauge", "Pa"),
                (FLUID_COUNT, "i8", "fluid particles among those the gauge averages (0: the gauge is dry, its "
                                    "reading the wall particles' alone)", None))


def statistics_variables(dim: int) -> tuple[tuple[str, str, str, str | None], ...]:
    """(name, netCDF dtype, long name, units or None for a count) of every per-step solver
    statistic, over time; the energies are those of mpsval.method.energy."""
    energy = energy_units(dim)
    return (("dt", "f8", "time step", "s"),
            ("ppe_iterations", "i8", "PPE solver iterations", None),
            ("ppe_residual", "f8", "relative PPE residual", "1"),
            ("n_free_surface", "i8", "fluid particles on the free surface", None),
            ("n_inactive", "i8", "fluid particles deactivated after leaving the domain", None),
            ("kinetic_energy", "f8", "kinetic energy of the active fluid, sum 1/2 m |u|^2", energy),
            ("potential_energy", "f8", "potential energy of the active fluid, sum m (-g . (r - r0)), 0 at the start",
             energy),
            ("wall_work", "f8", "work done on the fluid by the wall and dummy particles since the start "
                                "(trapezoidal in the step's start and end velocities)", energy))
