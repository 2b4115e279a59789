"""`mpsval info`: provenance and a summary of a run directory, from its files only."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mpsval.io import run_archive as ra


def status_line(run_dir: Path, record: dict) -> str:
    """The run's status, "interrupted" for a run recorded as running whose writer is gone."""
    status = record.get("status", "unknown")
    who = f"pid {record.get('pid')} on host {record.get('host')}, last heartbeat {record.get('heartbeat')}"
    if status != "running":
        return status
    if ra.writer_alive(run_dir):
        return f"running ({who})"
    return f"interrupted (the writer, {who}, is gone; continue with mpsval run --resume --out {run_dir})"


def _wall_lines(pr) -> list[str]:
    """The wall profile's extremes (probes.nc's wall_* variables, mpsval.method.wall_profile)."""
    wall, t = pr["wall_level"], pr["time"].values
    lines = [f"wall profile    x = {wall.attrs['wall_x']:g} m, {wall.size} gauges from z = {float(wall[0]):g} to "
             f"{float(wall[-1]):g} m"]
    for name, label, unit in (("wall_force", "force", "N/m"), ("wall_moment", "moment", "N m/m"),
                              ("wall_depth", "depth", "m"), ("wall_jet_thickness", "jet thickness", "m")):
        series = pr[name].values
        peak = int(np.argmax(series))
        lines.append(f"wall {label:<14} max {series[peak]:.4g} {unit} at t = {t[peak]:.4f} s")
    return lines


def summary(run_dir: Path) -> str:
    run_dir = ra.require_run(run_dir)
    try:
        record = ra.read_run_json(run_dir)
    except ra.ArchiveError as error:
        record = {"status": f"unknown ({error})"}
    lines = [f"run directory   {run_dir}", f"status          {status_line(run_dir, record)}"]
    if "error" in record and record.get("status") in ("failed", "interrupted"):
        lines.append(f"error           {record['error']}")
    prov = record.get("provenance", {})
    lines += [f"mpsval          {prov.get('mpsval_version')} (git {prov.get('git_commit')})",
              f"command         {' '.join(record.get('argv', []))}",
              f"started         {prov.get('date_created')}"]
    with ra.open_particles(run_dir) as ds:
        attrs = ds.attrs
        kinds = ds["kind"].values
        lines += [(f"case            {attrs.get('mpsval_case')}  method {attrs.get('mpsval_method')}  "
                  f"dx {attrs.get('mpsval_dx')} m  t_end {attrs.get('mpsval_t_end')} s"),
                  (f"particles       {kinds.size} ({int((kinds == 0).sum())} fluid, {int((kinds == 1).sum())} wall, "
                  f"{int((kinds == 2).sum())} dummy)")]
        snapshots = ds.sizes["time"]
        last = float(ds["time"][-1]) if snapshots else float("nan")
        lines.append(f"snapshots       {snapshots} complete, last at t = {last:.6g} s (step "
                     f"{int(ds['step'][-1]) if snapshots else 0})")
    with ra.open_probes(run_dir) as pr:
        lines.append(f"probe records   {pr.sizes['time']} steps, sampling rule {pr.attrs.get('sampling_rule')}")
        if pr.sizes["time"]:
            dt = pr["dt"].values
            lines.append(f"time step       {dt.min():.3g} .. {dt.max():.3g} s; PPE iterations mean "
                         f"{pr['ppe_iterations'].values.mean():.1f}; deactivated particles {int(pr['n_inactive'][-1])}")
            dry = ra.dry_gauges(pr)
            for k, name in enumerate(pr["station_name"].values):
                if dry[k]:
                    lines.append(f"gauge {name:<10} dry throughout (no fluid within its radius)")
                    continue
                series = pr["pressure"].values[:, k]
                peak = int(np.argmax(series))
                lines.append(f"gauge {name:<10} max {series[peak]:.1f} Pa at t = {float(pr['time'][peak]):.4f} s")
            if "wall_force" in pr:
                lines += _wall_lines(pr)
    lines.append(f"trusted sha256  {ra.trusted_digest(run_dir)} (case.toml, attributes, complete snapshots and records)")
    return "\n".join(lines)
