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


#: the wall profile's coordinates: the gauges' heights and the layers' mid-heights
WALL_LEVEL, WALL_LAYER = "wall_level", "wall_layer"
WALL_COORDINATES = ((WALL_LEVEL, "z of the wall profile's gauge (every l0 from the bed)"),
                    (WALL_LAYER, "mid-height z of the wall layer between two successive gauges"))
#: (name, netCDF dtype, dimension after time or None, long name, units or None for a count) of the
#: wall profile's measures: the fields of mpsval.method.wall_profile.WallReadings, which defines them
WALL_SERIES = (("wall_pressure", "f8", WALL_LEVEL, f"pressure at the wall profile's gauges ({SAMPLING_RULE})", "Pa"),
               ("wall_depth", "f8", None, "depth h at the wall: top of the near-wall column attached to the bed",
                "m"),
               ("wall_force", "f8", None, "wall force per unit width, integral of p dz over the profile (trapezoid)",
                "N m-1"),
               ("wall_moment", "f8", None, "moment of the wall force about the bed per unit width, integral of "
                                           "p (z - z_bed) dz", "N"),
               ("wall_band_particles", "i8", WALL_LAYER, "near-wall band fluid particles in the layer", None),
               ("wall_zero_pressure_share", "f8", WALL_LAYER, "share of the layer's near-wall band particles "
                                                              "with p <= 0", "1"),
               ("wall_free_surface_share", "f8", WALL_LAYER, "share of the layer's near-wall band particles "
                                                             "flagged free surface", "1"),
               ("wall_jet_thickness", "f8", None, "run-up jet thickness: mean extent from the wall of the "
                                                  "wall-attached fluid above the jet level (0: no jet)", "m"),
               ("wall_jet_speed", "f8", None, "run-up jet speed: mean vertical velocity of the wall-attached "
                                              "fluid above the jet level (NaN: no jet)", "m s-1"))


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
