"""`mpsval info`: provenance and a summary of a run directory, from its files only."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mpsval.io import run_archive as ra


def summary(run_dir: Path) -> str:
    run_dir = Path(run_dir)
    record = json.loads((run_dir / ra.RUN).read_text())
    lines = [f"run directory   {run_dir}", f"status          {record.get('status', 'unknown')}"]
    if "error" in record and record.get("status") == "failed":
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
            for k, name in enumerate(pr["station_name"].values):
                series = pr["pressure"].values[:, k]
                peak = int(np.argmax(series))
                lines.append(f"gauge {name:<10} max {series[peak]:.1f} Pa at t = {float(pr['time'][peak]):.4f} s")
    return "\n".join(lines)
