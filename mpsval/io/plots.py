"""Plots of a run directory, from its archive only: gauge pressures against time and particle
snapshots coloured by pressure (of a 3-D run, the slice through the fluid's middle y)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mpsval.io import run_archive as ra
from mpsval.kernels.constants import KIND_DUMMY, KIND_FLUID


def plot_probes(run_dir: Path, out: Path) -> Path:
    with ra.open_probes(run_dir) as pr:
        figure, axes = plt.subplots(figsize=(8, 4.5))
        dry = ra.dry_gauges(pr)
        for k, name in enumerate(pr["station_name"].values):
            label = f"{name} (dry throughout)" if dry[k] else str(name)
            axes.plot(pr["time"].values, pr["pressure"].values[:, k] / 1e3, lw=0.8, label=label)
        axes.set_xlabel("t (s)")
        axes.set_ylabel(f"pressure (kPa), {pr.attrs['sampling_rule']}")
        axes.set_title(pr.attrs["title"])
        axes.grid(alpha=0.3)
        if pr.sizes["station"]:
            axes.legend(fontsize="small")
    path = out / "probes.png"
    figure.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(figure)
    return path


def mid_slice(y: np.ndarray, fluid: np.ndarray, spacing: float) -> tuple[np.ndarray, float]:
    """The particles within half a spacing of the fluid's middle plane y = y_c (the fluid particle's y
    nearest the fluid's median y), and y_c: what a 3-D snapshot shows in the x-z plane."""
    median = np.median(y[fluid])
    centre = float(y[fluid][np.argmin(np.abs(y[fluid] - median))])
    return np.abs(y - centre) < 0.5 * spacing, centre


def plot_snapshot(run_dir: Path, out: Path, index: int) -> Path:
    """The x-z plane coloured by pressure, without the dummies; of a 3-D run the slice of mid_slice."""
    with ra.open_particles(run_dir) as ds:
        count = ds.sizes["time"]
        snap = ds.isel(time=index)
        kind = ds["kind"].values
        shown = kind != KIND_DUMMY
        title = f"{ds.attrs['title']}, t = {float(snap['time']):.4f} s"
        if "y" in snap:
            in_slice, centre = mid_slice(snap["y"].values, kind == KIND_FLUID, float(ds.attrs["mpsval_dx"]))
            shown &= in_slice
            title += f", slice y = {centre:.4g} m"
        figure, axes = plt.subplots(figsize=(9, 4.5))
        points = axes.scatter(snap["x"].values[shown], snap["z"].values[shown], c=snap["p"].values[shown] / 1e3,
                              s=2, cmap="viridis", vmin=0.0)
        figure.colorbar(points, ax=axes, label="p (kPa)")
        axes.set_aspect("equal")
        axes.set_xlabel("x (m)")
        axes.set_ylabel("z (m)")
        axes.set_title(title)
    path = out / f"snapshot_{index % count:06d}.png"
    figure.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(figure)
    return path


def plot_run(run_dir: Path, snapshots: list[int] | None = None, out: Path | None = None) -> list[Path]:
    """probes.png and one PNG per requested snapshot (default: the last) in out (default RUN_DIR/plots)."""
    run_dir = ra.require_run(run_dir)
    snapshots = snapshots or [-1]
    with ra.open_particles(run_dir) as ds:
        count = ds.sizes["time"]
    # every request is checked before anything is written
    for index in snapshots:
        if not -count <= index < count:
            raise ra.RequestError(f"--snapshot {index} does not exist; the run has {count} complete snapshots "
                                  f"(0 to {count - 1}, or -{count} to -1 from the end)")
    out = ra.output_directory(out if out is not None else run_dir / "plots")
    return [plot_probes(run_dir, out)] + [plot_snapshot(run_dir, out, k) for k in snapshots]
