"""The impacted wall's measures, sampled every step where a case declares its ``[wall_profile]``.

With l0 the particle spacing, z_b the bed at the wall, x_w the wall's surface line and
d = s (x - x_w) the distance from it into the fluid (s = +1 when the fluid lies at x > x_w, -1 when
at x < x_w), GAP = GAP_OVER_L0 l0 and H the initial fluid height above the bed:

- **Pressure profile** p(z_k) at the gauges z_k = z_b + k l0, k = 0 ... K, K = floor(height / l0),
  on the wall line x = x_w, each read with the rule of the case's gauges (mpsval.method.probes: the
  mean pressure of the wall and fluid particles within ``radius_over_l0`` l0, 0 where none is).
- **Near-wall band**: the fluid particles still in the flow with d <= ``band_over_l0`` l0 (one pushed
  past the wall line, d < 0, included).
- **Depth at the wall** h: the top (z + l0/2, above z_b) of the band's column attached to the bed:
  the band's particles sorted by height from the lowest, which must lie within GAP of the bed, up to
  the first one more than GAP above the one below it; 0 when none lies within GAP of the bed. Not the
  highest band particle: a droplet falling past the wall, or a splash thrown off the jet, would set
  that; the attached column is what a depth gauge on the wall reads, and the still tank's top row at
  H - l0/2 gives h = H exactly.
- **Wall force and moment** per unit width, F = integral p dz and M = integral p (z - z_b) dz over
  the profile by the trapezoidal rule (N/m and N m/m); in still water of depth H <= height,
  F = rho g H^2/2 and M = rho g H^3/6 up to the gauges' own error.
- **Shares by height**: in each layer k, z_b + k l0 <= z < z_b + (k + 1) l0 (between gauges k and
  k + 1), the band's particle count, the share of them with p <= 0 ("p = 0": the free surface's
  pressure is 0, and so are the negative ones that ``clip_negative_pressure``, on by default, clips)
  and the share flagged free surface; NaN for a layer without band particles.
- **Run-up jet**: the fluid attached to the wall above the jet level z_j = z_b + ``jet_level``
  (default H), up to the column top z_b + h. The rows z_j + m l0 <= z < z_j + (m + 1) l0 below
  z_b + h each hold a run: the row's fluid particles sorted by d, from the nearest, which must lie
  within GAP of the wall, up to the first one more than GAP beyond the one before. **Thickness**: the
  mean over those rows of the run's extent from the wall, its farthest d + l0/2 (0 for a row without
  a run); **speed**: the mean vertical velocity w of the runs' particles. Thickness 0 and speed NaN
  when h <= jet_level: there is no jet.

GAP = 2 l0 lets one lattice row or column be missing inside the fluid (a disordered particle set
leaves such holes) and ends a run at the first wider one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mpsval.cases import WallProfile
from mpsval.method.probes import mean_within_radius
from mpsval.method.series import WALL_LAYER, WALL_LEVEL, WALL_SERIES

#: the widest step between neighbours, over l0, that keeps a column or a row attached
GAP_OVER_L0 = 2.0


class WallReadings(NamedTuple):
    """The impacted wall's measures at one instant (or, stacked, over the steps: time first)."""

    wall_pressure: np.ndarray  # (levels,) Pa
    wall_depth: float  # h, m
    wall_force: float  # N/m
    wall_moment: float  # N m/m, about the bed
    wall_band_particles: np.ndarray  # (layers,) band particles per layer
    wall_zero_pressure_share: np.ndarray  # (layers,)
    wall_free_surface_share: np.ndarray  # (layers,)
    wall_jet_thickness: float  # m
    wall_jet_speed: float  # m/s


def attached(rows: np.ndarray, distance: np.ndarray, gap: float) -> np.ndarray:
    """Which points belong to the run attached to distance 0 in their row: in each row, sorted by
    distance, the points from the first, if it lies within ``gap`` of 0, up to the first step of
    more than ``gap``. A mask in the points' order."""
    order = np.lexsort((distance, rows))
    row, value = rows[order], distance[order]
    start = np.ones(len(row), dtype=bool)
    start[1:] = row[1:] != row[:-1]
    step = np.where(start, value, value - np.concatenate([[0.0], value[:-1]]))
    breaks = np.cumsum(step > gap)
    first = np.maximum.accumulate(np.where(start, np.arange(len(row)), 0))
    # no break from the row's first point up to this one (the first's own included)
    mask = np.zeros(len(row), dtype=bool)
    mask[order] = breaks - breaks[first] + (step[first] > gap) == 0
    return mask


@dataclass(frozen=True)
class WallProbe:
    """The gauges and bands of a case's wall profile at spacing l0 (see the module docstring)."""

    profile: WallProfile
    l0: float
    levels: np.ndarray  # z_k of the gauges, m

    @classmethod
    def create(cls, profile: WallProfile, l0: float) -> WallProbe:
        count = int(np.floor(profile.height / l0 + 1e-9)) + 1
        return cls(profile, l0, profile.bed + l0 * np.arange(count))

    @property
    def layers(self) -> np.ndarray:
        """The mid-height of each layer between successive gauges, m."""
        return 0.5 * (self.levels[1:] + self.levels[:-1])

    def shape_of(self, dimension: str | None) -> tuple[int, ...]:
        """The shape of one step's value of a measure over ``dimension`` (a WALL_SERIES entry's: the
        gauges, the layers, or None for a scalar)."""
        return {WALL_LEVEL: (len(self.levels),), WALL_LAYER: (len(self.levels) - 1,), None: ()}[dimension]

    def attributes(self, fluid_top: float) -> dict:
        """The declaration as netCDF attributes (lengths in m), with the initial fluid height above
        the bed, ``fluid_top`` the initial fluid's top z."""
        wall = self.profile
        return {"wall_x": wall.x, "fluid_side": wall.fluid_side, "bed": wall.bed, "height": wall.height,
                "jet_level": wall.jet_level, "band_width": wall.band_over_l0 * self.l0,
                "gauge_radius": wall.radius_over_l0 * self.l0, "initial_fluid_height": fluid_top - wall.bed}

    def sample(self, pos: np.ndarray, vel: np.ndarray, p: np.ndarray, kind: np.ndarray, free_surface: np.ndarray,
               fluid: np.ndarray) -> WallReadings:
        """The measures of the particles ``pos`` ... with ``fluid`` the indices of the fluid still in the flow."""
        wall, l0, bed = self.profile, self.l0, self.profile.bed
        radius = wall.radius_over_l0 * l0
        # the gauges see only particles within their radius of the wall line
        strip = np.flatnonzero(np.abs(pos[:, 0] - wall.x) <= radius)
        points = np.column_stack([np.full(len(self.levels), wall.x), self.levels])
        pressure, _ = mean_within_radius(points, np.full(len(points), radius), pos[strip], p[strip], kind[strip])
        force = float(np.trapezoid(pressure, self.levels))
        moment = float(np.trapezoid(pressure * (self.levels - bed), self.levels))

        gap = GAP_OVER_L0 * l0
        distance = wall.into_fluid * (pos[fluid, 0] - wall.x)
        height = pos[fluid, -1] - bed
        band = fluid[distance <= wall.band_over_l0 * l0]
        band_height = pos[band, -1] - bed
        column = attached(np.zeros(len(band), dtype=np.int64), band_height, gap)
        depth = float(band_height[column].max() + 0.5 * l0) if column.any() else 0.0

        layer = np.floor(band_height / l0).astype(np.int64)
        inside = (band_height >= 0.0) & (layer < len(self.levels) - 1)
        count, zero, surface = (np.bincount(layer[inside], weights=weights, minlength=len(self.levels) - 1)
                                for weights in (None, (p[band] <= 0.0)[inside].astype(np.float64),
                                                free_surface[band][inside].astype(np.float64)))
        with np.errstate(invalid="ignore", divide="ignore"):
            zero_share, surface_share = zero / count, surface / count

        thickness, speed = 0.0, np.nan
        if depth > wall.jet_level:
            rising = (height >= wall.jet_level) & (height < depth)
            rows = np.floor((height[rising] - wall.jet_level) / l0).astype(np.int64)
            run = attached(rows, distance[rising], gap)
            extent = np.zeros(max(1, int(np.ceil((depth - wall.jet_level) / l0 - 1e-9))))
            np.maximum.at(extent, rows[run], distance[rising][run] + 0.5 * l0)
            thickness = float(extent.mean())
            speed = float(vel[fluid[rising][run], -1].mean()) if run.any() else np.nan
        return WallReadings(pressure, depth, force, moment, count.astype(np.int64), zero_share, surface_share,
                            thickness, speed)


def stack(readings: list[WallReadings], probe: WallProbe) -> WallReadings:
    """Readings of successive steps as one WallReadings of arrays with time first (explicit shapes:
    a run may hold no step)."""
    series = {name: np.array([getattr(r, name) for r in readings], dtype=dtype).reshape(len(readings),
                                                                                      *probe.shape_of(dimension))
              for name, dtype, dimension, _, _ in WALL_SERIES}
    return WallReadings(**series)
