"""The wall profile's measures (mpsval.method.wall_profile): exact on hand-built particle sets, and
the still tank's rho g (H - z), F = rho g H^2/2, M = rho g H^3/6 and h = H; the case-file table and
the report's figure of the profile."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
import xarray as xr

from mpsval.cases import WallProfile
from mpsval.cases.builtin import builtin_case
from mpsval.cases.schema import CaseFileError, case_to_toml, parse_case
from mpsval.kernels.constants import KIND_FLUID, KIND_WALL
from mpsval.method.simulate import simulate
from mpsval.method.wall_profile import WallProbe
from mpsval.vv import report_plots as plots

L0 = 0.01
WALL_X = 0.5
BED = 0.37  # off the origin: the moment is about the bed, not about z = 0


def lattice(columns: range, rows: range, side: float) -> np.ndarray:
    """Lattice centres in columns i (x = WALL_X + side (i + 1/2) l0) and rows j (z = BED + (j + 1/2) l0)."""
    i, j = np.meshgrid(np.array(columns), np.array(rows), indexing="ij")
    return np.column_stack([WALL_X + side * (i.ravel() + 0.5) * L0, BED + (j.ravel() + 0.5) * L0])


def sample(probe: WallProbe, fluid_pos: np.ndarray, p=None, w=None, free_surface=None, wall_pos=None):
    """The probe's readings of fluid particles at ``fluid_pos`` (and wall particles at ``wall_pos``)."""
    wall_pos = np.zeros((0, 2)) if wall_pos is None else wall_pos
    pos = np.vstack([fluid_pos, wall_pos])
    n, nf = len(pos), len(fluid_pos)
    kind = np.r_[np.full(nf, KIND_FLUID), np.full(len(wall_pos), KIND_WALL)]
    vel = np.zeros((n, 2))
    vel[:nf, 1] = 0.0 if w is None else w
    pressure = np.ones(n) if p is None else p
    surface = np.zeros(n, dtype=bool) if free_surface is None else np.r_[free_surface, np.zeros(n - nf, bool)]
    return probe.sample(pos, vel, pressure, kind, surface, np.arange(nf))


def probe(height=0.2, jet_level=0.1, band_over_l0=2.0) -> WallProbe:
    return WallProbe.create(WallProfile(WALL_X, "-x", height, jet_level, BED, band_over_l0), L0)


def test_force_and_moment_integrate_a_linear_profile_exactly():
    # catches: the moment about z = 0 instead of the bed, the integral without the gauges' heights
    # (unit spacing), a gauge reading other than the mean within its radius
    a, b, height = 3000.0, -9810.0, 0.2
    # a full lattice on both sides of the wall line around every gauge: each gauge's neighbourhood is
    # symmetric about it, so its mean of a linear field is the field at the gauge
    fluid, wall = lattice(range(4), range(-4, 25), -1.0), lattice(range(4), range(-4, 25), 1.0)
    pos = np.vstack([fluid, wall])
    readings = sample(probe(height), fluid, p=a + b * (pos[:, 1] - BED), wall_pos=wall)
    levels = BED + L0 * np.arange(21)
    np.testing.assert_allclose(readings.wall_pressure, a + b * (levels - BED), rtol=0, atol=1e-9)
    assert readings.wall_force == pytest.approx(a * height + b * height ** 2 / 2, rel=1e-12)
    # the trapezoid's integral of the quadratic p (z - z_b): exact but for b L l0^2 / 6
    assert readings.wall_moment == pytest.approx(a * height ** 2 / 2 + b * (height ** 3 / 3 + height * L0 ** 2 / 6),
                                                 rel=1e-12)


def test_depth_is_the_top_of_the_column_attached_to_the_bed():
    # catches: the highest particle of the band (the droplet) as the depth, the particle's centre
    # instead of its top, particles beyond the band counted
    column = lattice(range(2), range(12), -1.0)           # 12 rows: top at 0.12 above the bed
    droplet = lattice(range(1), range(15, 16), -1.0)       # 3 l0 above the column: detached
    far = lattice(range(5, 6), range(20), -1.0)            # beyond the band of 2 l0: not the wall's
    readings = sample(probe(), np.vstack([column, droplet, far]))
    assert readings.wall_depth == pytest.approx(0.12, abs=1e-12)
    # a band whose lowest particle is more than 2 l0 above the bed: the wall is dry
    lifted = lattice(range(2), range(3, 10), -1.0)
    assert sample(probe(), lifted).wall_depth == 0.0


def test_shares_count_the_band_particles_of_each_layer():
    # catches: p < 0 for "p = 0" (the solver clamps to 0), particles beyond the band counted, the
    # free-surface share over all layers, an empty layer as 0 instead of NaN
    band = lattice(range(2), range(6), -1.0)               # rows 0-5, two particles each
    far = lattice(range(6, 7), range(6), -1.0)             # beyond the band, p = 0 and free surface
    pos = np.vstack([band, far])
    row = np.round((pos[:, 1] - BED) / L0 - 0.5).astype(int)
    column = np.round((WALL_X - pos[:, 0]) / L0 - 0.5).astype(int)
    p = np.where((row == 2) & (column == 0), 0.0, 500.0)
    p[len(band):] = 0.0
    surface = row == 3
    surface[len(band):] = True
    readings = sample(probe(), pos, p=p, free_surface=surface)
    np.testing.assert_array_equal(readings.wall_band_particles[:7], [2, 2, 2, 2, 2, 2, 0])
    np.testing.assert_array_equal(readings.wall_zero_pressure_share[:6], [0, 0, 0.5, 0, 0, 0])
    np.testing.assert_array_equal(readings.wall_free_surface_share[:6], [0, 0, 0, 1, 0, 0])
    assert np.isnan(readings.wall_zero_pressure_share[6:]).all() and np.isnan(readings.wall_free_surface_share[6:]).all()


def test_the_jet_is_the_fluid_attached_to_the_wall_above_the_jet_level():
    # catches: every particle of a row counted (the detached blob), the thickness without the
    # particles' half width, the speed over the whole fluid
    pool = lattice(range(20), range(10), -1.0)             # up to the jet level 0.1 above the bed
    sheet = lattice(range(3), range(10, 16), -1.0)         # 3 l0 thick, up to 0.16
    blob = lattice(range(8, 11), range(10, 13), -1.0)      # 5 l0 from the sheet: not attached
    pos = np.vstack([pool, sheet, blob])
    w = np.r_[np.zeros(len(pool)), np.full(len(sheet), 2.0), np.full(len(blob), -5.0)]
    readings = sample(probe(), pos, w=w)
    assert readings.wall_depth == pytest.approx(0.16, abs=1e-12)
    assert readings.wall_jet_thickness == pytest.approx(3 * L0, abs=1e-12)
    assert readings.wall_jet_speed == pytest.approx(2.0, abs=1e-12)
    # below the jet level there is no jet
    still = sample(probe(), pool)
    assert still.wall_jet_thickness == 0.0 and np.isnan(still.wall_jet_speed)


@pytest.fixture(scope="module")
def still_tank():
    case = builtin_case("hydrostatic")
    depth = case.fluid_top()
    case = dataclasses.replace(case, wall_profile=WallProfile(case.tank.width, "-x", 1.5 * depth, depth))
    return simulate(case, "mps", dx=case.dx, t_end=0.3).to_xarray(), case


def test_the_still_tank_gives_the_hydrostatic_profile_force_moment_and_depth(still_tank):
    # catches: the force without the gauges' heights, the depth of the top particle's centre, the
    # gauges off the wall line; tolerances: the gauges' own error near the bed corner and the
    # surface (a few % of rho g H at dx = H/20), measured 2.3 % on F and 1.8 % on M with mps
    series, case = still_tank
    depth, rho_g = case.fluid_top(), case.rho * -case.gravity[1]
    late = series.isel(time=series.time > 0.15)
    z = series.wall_level.values
    error = late.wall_pressure.mean("time").values / (rho_g * depth) - np.clip(depth - z, 0, None) / depth
    assert np.sqrt(np.mean(error ** 2)) < 0.025 and np.abs(error).max() < 0.06
    assert float(late.wall_force.mean()) == pytest.approx(rho_g * depth ** 2 / 2, rel=0.04)
    assert float(late.wall_moment.mean()) == pytest.approx(rho_g * depth ** 3 / 6, rel=0.04)
    assert float(late.wall_depth.mean()) == pytest.approx(depth, abs=0.25 * case.dx)
    assert (series.wall_jet_thickness.values == 0.0).all()
    assert series.wall_level.attrs["initial_fluid_height"] == depth and series.wall_force.attrs["units"] == "N m-1"


def test_the_case_file_table_defaults_to_one_and_a_half_fluid_heights():
    # catches: the defaults not resolved against the fluid height, the table not written back
    data = {"name": "t", "dx": 0.01, "t_end": 0.1, "tank": {"width": 0.4, "height": 0.6},
            "fluid": [{"type": "rectangle", "x0": 0.0, "z0": 0.0, "x1": 0.2, "z1": 0.2}],
            "wall_profile": {"x": 0.4, "fluid_side": "-x"}}
    case = parse_case(data)
    assert case.wall_profile == WallProfile(0.4, "-x", pytest.approx(0.3), 0.2)
    assert parse_case(tomllib.loads(case_to_toml(case))) == case
    with pytest.raises(CaseFileError, match=r"wall_profile.fluid_side = 'x'; allowed: -x, \+x"):
        parse_case(data | {"wall_profile": {"x": 0.4, "fluid_side": "x"}})
    with pytest.raises(CaseFileError, match=r"wall_profile.bed = 0.3 is out of range; allowed wall_profile.bed < "):
        parse_case(data | {"wall_profile": {"x": 0.4, "fluid_side": "-x", "bed": 0.3}})
    with pytest.raises(CaseFileError, match=r"wall_profile at x = 0\.4 from z = 0 to 2 reaches outside the domain"):
        parse_case(data | {"wall_profile": {"x": 0.4, "fluid_side": "-x", "height": 2.0}})


@pytest.mark.parametrize("name", ["dam-break-lobovsky", "dam-break-hu-kashiwagi", "flip-through-hattori"])
def test_the_impacted_walls_of_the_dam_breaks_and_the_flume_are_declared(name):
    case = builtin_case(name)
    assert case.wall_profile is not None and case.wall_profile.x == case.tank.width
    assert case.wall_profile.height == pytest.approx(1.5 * case.fluid_top())


def synthetic_task(bed_pressure: np.ndarray, dt: float = 1e-3) -> xr.Dataset:
    """A task archive's wall series with the given pressure at the bed gauge."""
    t = dt * np.arange(1, len(bed_pressure) + 1)
    levels = np.linspace(0.0, 0.45, 10)
    pressure = bed_pressure[:, None] * (1.0 - levels / 0.45)[None, :]
    level_attrs = {"bed": 0.0, "initial_fluid_height": 0.3}
    return xr.Dataset({"wall_pressure": (("time", "wall_level"), pressure),
                       "wall_depth": ("time", np.full(len(t), 0.2)), "wall_force": ("time", pressure.sum(axis=1)),
                       "gauge_z": ("gauge", [0.003])},
                      coords={"time": t, "wall_level": ("wall_level", levels, level_attrs), "gauge": ["sensor1"]})


def test_the_report_draws_the_profile_at_the_impact_its_peak_and_the_later_key_instants(tmp_path):
    # catches: the impact taken elsewhere than the first crossing, key instants before the peak kept, an experiment
    # required (the report must draw without the data directory)
    t = 1e-3 * np.arange(1, 1001)
    bed = np.where(t < 0.4, 0.0, 2943.0 * (0.5 + 2.0 * np.exp(-((t - 0.45) / 0.01) ** 2)))
    task = synthetic_task(bed)
    chosen = plots.wall_instants(task, 2943.0, [0.2, 0.6, 0.8, 0.9])
    assert [name for name, _ in chosen] == ["impact", "peak", "", ""]
    assert chosen[0][1] == pytest.approx(0.4, abs=0.006) and chosen[1][1] == pytest.approx(0.45, abs=0.002)
    assert [t for _, t in chosen[2:]] == [0.6, 0.8]
    style = plots.HistoryStyle(["sensor1"], 2943.0, "p/(rho g H)", 1.0, "t (s)", {})
    assert plots.plot_wall_profile({"run": task}, style, [0.6], "test", tmp_path / "a.png").stat().st_size > 0
    with_experiment = dataclasses.replace(style, overlays={"sensor1": (t, bed / 2943.0)})
    assert plots.plot_wall_profile({"run": task}, with_experiment, [0.6], "test", tmp_path / "b.png").is_file()
