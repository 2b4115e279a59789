"""Experimental reference series read from the shared data directory (never copied into the project).

The directory is ``$MPSVAL_DATA`` when set, else ``../shared/data`` beside the repository when it
exists (the same rule as ``mpsval vv --data-dir``); :func:`data_dir` returns None when neither is
there, so that callers can skip with a reason.

Surge front of a collapsing column of width a (the fluid against the wall at x = 0) and height
2a (Martin & Moyce's n^2 = 2, the column of Koshizuka & Oka 1996 too). Every series is returned
in the normalisation of Martin & Moyce (1952): T = t sqrt(2 g / a), Z = x_front / a (Z = 1 at
release). Sources, as the data READMEs give them:

- ``pysph/mm_data_1.csv``, ``pysph/mm_data_2.csv``: Martin & Moyce (1952) Fig. 3, n^2 = 2,
  a = 1.125 in and 2.25 in, already in (T, Z); digitised by the PySPH developers.
- ``pysph/ko_data.csv``: Koshizuka & Oka (1996), experiment, in (T, Z); digitised by PySPH.
- ``dualsphysics/EXP_X-DamTipPosition_Koshizuka_Oka1996.txt``: the same experiment digitised for
  DualSPHysics, Froude-rescaled to a = 1 m (t in s, x in m = Z): T = t sqrt(2 g / 1 m).
- ``pysph/ko_mps_data.csv``: the MPS computation of Koshizuka & Oka (1996), not an experiment.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPOSITORY = Path(__file__).resolve().parents[2]
#: gravity used to rescale the DualSPHysics series (the one its README assumes)
GRAVITY = 9.81
#: column width of the Froude-rescaled DualSPHysics series, m
DUALSPHYSICS_WIDTH = 1.0


def data_dir() -> Path | None:
    """The reference-data directory: $MPSVAL_DATA, else ../shared/data beside the repository, else None."""
    if os.environ.get("MPSVAL_DATA"):
        path = Path(os.environ["MPSVAL_DATA"])
        return path if path.is_dir() else None
    candidate = REPOSITORY.parent / "shared" / "data"
    return candidate if candidate.is_dir() else None


@dataclass(frozen=True)
class Series:
    """A surge-front series in T = t sqrt(2 g / a), Z = x_front / a."""

    name: str
    source: str
    experiment: bool
    T: np.ndarray
    Z: np.ndarray

    def at(self, T) -> np.ndarray:
        """Z interpolated linearly at T; NaN outside the series' range."""
        return np.interp(T, self.T, self.Z, left=np.nan, right=np.nan)


def _columns(path: Path) -> np.ndarray:
    """The two numeric columns of a CSV or whitespace-separated file; other lines are skipped."""
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.lstrip().startswith("#"):
            continue
        fields = line.replace(",", " ").split()
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            continue  # comments, header names and citations
    data = np.array(rows, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != 2 or len(data) < 3:
        raise ValueError(f"{path}: expected two numeric columns, found {data.shape}")
    return data


def surge_front(directory: Path | None = None) -> list[Series]:
    """The surge-front series (experiments first, then Koshizuka & Oka's MPS result)."""
    directory = data_dir() if directory is None else Path(directory)
    if directory is None:
        raise FileNotFoundError("no reference-data directory: set MPSVAL_DATA or provide ../shared/data")
    series = []
    for name, file, source in (
            ("Martin & Moyce 1952, a = 1.125 in", "pysph/mm_data_1.csv", "Martin & Moyce (1952) Fig. 3 via PySPH"),
            ("Martin & Moyce 1952, a = 2.25 in", "pysph/mm_data_2.csv", "Martin & Moyce (1952) Fig. 3 via PySPH"),
            ("Koshizuka & Oka 1996 (PySPH)", "pysph/ko_data.csv", "Koshizuka & Oka (1996) experiment via PySPH")):
        data = _columns(directory / file)
        series.append(Series(name, source, True, data[:, 0], data[:, 1]))
    data = _columns(directory / "dualsphysics" / "EXP_X-DamTipPosition_Koshizuka_Oka1996.txt")
    time_scale = math.sqrt(2.0 * GRAVITY / DUALSPHYSICS_WIDTH)
    series.append(Series("Koshizuka & Oka 1996 (DualSPHysics)", "Koshizuka & Oka (1996) experiment via DualSPHysics",
                         True, data[:, 0] * time_scale, data[:, 1] / DUALSPHYSICS_WIDTH))
    data = _columns(directory / "pysph" / "ko_mps_data.csv")
    series.append(Series("Koshizuka & Oka 1996 MPS", "Koshizuka & Oka (1996) MPS computation via PySPH",
                         False, data[:, 0], data[:, 1]))
    return series


def envelope(series: list[Series], T) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lowest Z, highest Z, number of series) at each T over the series that cover it."""
    values = np.array([s.at(np.asarray(T, dtype=np.float64)) for s in series])
    count = np.count_nonzero(np.isfinite(values), axis=0)
    with np.errstate(all="ignore"):
        low = np.where(count > 0, np.nanmin(np.where(np.isfinite(values), values, np.inf), axis=0), np.nan)
        high = np.where(count > 0, np.nanmax(np.where(np.isfinite(values), values, -np.inf), axis=0), np.nan)
    return low, high, count
