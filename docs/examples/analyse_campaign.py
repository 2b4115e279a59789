"""Analyse a run against a V&V campaign with xarray and matplotlib: one gauge's pressure against the
experiment, and the pressure along the wall that holds the gauge at a chosen time.

    python docs/examples/analyse_campaign.py CAMPAIGN/vv.nc RUN_DIR OUT [--gauge NAME] [--time T]

CAMPAIGN/vv.nc is the archive of `mpsval vv`; its ``/validation/<case>`` group gives the case's
pressure scale and time scale and names the experiment series of each gauge (attribute
``overlay_<gauge>``), which ``/experiment/<case>`` holds as ``<name>_x``, ``<name>_y`` in those
scaled units. RUN_DIR is a run of the same case (`mpsval run CASE --out RUN_DIR`): ``probes.nc``
holds every step's gauge pressures, ``particles.nc`` the snapshots; :func:`mpsval.io.open_run`
opens both, with time as float seconds, holding only the records the run completed. The PNGs go to
OUT; one line per figure on stdout says what it shows. docs/examples/README.md says more.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from mpsval.io import open_run
from mpsval.vv.metrics import SMOOTHING, smoothed


def arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("archive", type=Path, help="the campaign's V&V archive (vv.nc)")
    parser.add_argument("run", type=Path, help="a run directory of one of the campaign's cases")
    parser.add_argument("out", type=Path, help="directory for the PNGs (created)")
    parser.add_argument("--gauge", help="gauge of the run (default: its first)")
    parser.add_argument("--time", type=float, help="simulated time of the wall profile, s (default: the last "
                                                   "snapshot; the nearest snapshot is drawn)")
    return parser.parse_args(argv)


def campaign_groups(archive: Path, case: str) -> tuple[xr.Dataset, xr.Dataset]:
    """``/validation/<case>`` and ``/experiment/<case>`` of the V&V archive, in memory."""
    with xr.open_datatree(archive, engine="netcdf4") as tree:
        cases = sorted(tree["validation"].children) if "validation" in tree else []
        if case not in cases:
            raise SystemExit(f"{archive} has no validation case {case!r} (it has: {', '.join(cases) or 'none'})")
        return tree[f"validation/{case}"].to_dataset().load(), tree[f"experiment/{case}"].to_dataset().load()


def flag(variable: xr.DataArray, meaning: str) -> int:
    """The value of a CF flag variable that stands for ``meaning``."""
    return int(variable.attrs["flag_values"][variable.attrs["flag_meanings"].split().index(meaning)])


def plot_gauge(probes: xr.Dataset, gauge: int, validation: xr.Dataset, experiment: xr.Dataset, title: str,
               path: Path) -> str:
    """The gauge's raw pressure (faint) and its centred 10 ms average (bold) over the case's scale,
    and the experiment's series of that gauge where the campaign names one."""
    name = str(probes.station_name.values[gauge])
    scale, time_scale = float(validation.attrs["pressure_scale"]), float(validation.attrs["time_scale"])
    t = probes.time.values
    p = probes.pressure.isel(station=gauge).values / scale
    fig, ax = plt.subplots(figsize=(8.0, 4.0))
    ax.plot(t * time_scale, p, linewidth=0.6, alpha=0.3, color="C0", label="raw")
    ts, ps = smoothed(t, p, SMOOTHING)
    ax.plot(ts * time_scale, ps, linewidth=1.5, color="C0", label=f"{SMOOTHING * 1000:g} ms average")
    series = validation.attrs.get(f"overlay_{name}")
    if series:
        x, y = experiment[f"{series}_x"].values, experiment[f"{series}_y"].values
        ax.plot(x, y, color="black", linewidth=0.8, label=f"experiment ({series})")
        said = f"experiment `{series}` ({x.size} points)"
    else:
        said = f"no experiment series (reference: {experiment.attrs.get('status', 'none')})"
    ax.set_xlabel(validation.attrs["time_label"])
    ax.set_ylabel(validation.attrs["pressure_label"])
    save(fig, ax, f"{title}: gauge {name}", path)
    return f"gauge {name}: {t.size} records, {said} -> {path}"


def save(fig, ax, title: str, path: Path) -> None:
    """The figure with its title, grid and legend, written to ``path`` and closed."""
    ax.set_title(title, fontsize=10)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_wall_profile(particles: xr.Dataset, probes: xr.Dataset, gauge: int, time: float, scale: float,
                      label: str, title: str, path: Path) -> str:
    """p over ``scale`` of the wall particles on the line of the wall particle nearest the gauge
    (the same x or the same z, whichever holds more of them) at the snapshot nearest ``time``."""
    snapshot = particles.sel(time=time, method="nearest")
    wall = particles.kind.values == flag(particles.kind, "wall")
    x, z, p = snapshot.x.values[wall], snapshot.z.values[wall], snapshot.p.values[wall] / scale
    at = np.array([float(probes.station_x[gauge]), float(probes.station_z[gauge])])
    nearest = int(np.argmin(np.hypot(x - at[0], z - at[1])))
    tolerance = 0.25 * float(particles.attrs["mpsval_dx"])
    column, row = abs(x - x[nearest]) < tolerance, abs(z - z[nearest]) < tolerance
    along, line, axis = (z, column, "z") if column.sum() >= row.sum() else (x, row, "x")
    order = np.argsort(along[line])
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    ax.plot(along[line][order], p[line][order], "o-", markersize=3, linewidth=1.0)
    ax.axvline(at[0 if axis == "x" else 1], color="0.5", linestyle="--", linewidth=0.8,
               label=f"gauge {probes.station_name.values[gauge]}")
    ax.set_xlabel(f"{axis} along the wall (m)")
    ax.set_ylabel(label)
    instant = float(snapshot.time)
    save(fig, ax, f"{title}: wall pressure at t = {instant:.4g} s", path)
    fixed = "x" if axis == "z" else "z"
    return (f"wall profile at t = {instant:.4g} s: {int(line.sum())} wall particles along {axis} at {fixed} = "
            f"{(x if axis == 'z' else z)[nearest]:.4g} m -> {path}")


def main(argv: list[str] | None = None) -> int:
    args = arguments(argv)
    particles, probes = open_run(args.run)
    case, method = particles.attrs["mpsval_case"], particles.attrs["mpsval_method"]
    validation, experiment = campaign_groups(args.archive, case)
    names = [str(n) for n in probes.station_name.values]
    if not names:
        raise SystemExit(f"the run {args.run} has no gauge")
    if args.gauge is not None and args.gauge not in names:
        print(f"analyse_campaign: --gauge {args.gauge!r} is no gauge of the run (it has: {', '.join(names)})",
              file=sys.stderr)
        return 2
    times = particles.time.values
    if args.time is not None and not times[0] <= args.time <= times[-1]:
        print(f"analyse_campaign: --time {args.time:g} is outside the run's snapshots, {times[0]:g} to "
              f"{times[-1]:g} s", file=sys.stderr)
        return 2
    gauge = names.index(args.gauge) if args.gauge is not None else 0
    title = f"{case}, {method}, dx = {float(particles.attrs['mpsval_dx']):g} m"
    args.out.mkdir(parents=True, exist_ok=True)
    print(plot_gauge(probes, gauge, validation, experiment, title, args.out / f"gauge_{names[gauge]}.png"))
    print(plot_wall_profile(particles, probes, gauge, times[-1] if args.time is None else args.time,
                            float(validation.attrs["pressure_scale"]), validation.attrs["pressure_label"], title,
                            args.out / "wall_profile.png"))
    if method in validation.preset.values:
        rows = validation[["simulated", "reference", "check", "gated"]].sel(preset=method).to_dataframe()
        meanings = dict(zip(validation.check.attrs["flag_values"].tolist(),
                            validation.check.attrs["flag_meanings"].split(), strict=True))
        rows["check"] = rows["check"].map(meanings)
        print(f"the campaign's rows of {method}:")
        print(rows.drop(columns="preset").to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
