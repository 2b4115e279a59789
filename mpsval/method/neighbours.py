"""The neighbour lists of a step and the Verlet cache that reuses them across steps."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.method.settings import Setting


def restricted(nbrs: fk.Neighbours, rows: np.ndarray, neighbours: np.ndarray) -> fk.Neighbours:
    """``nbrs`` with the rows i where ``rows[i]`` is False left empty and, in the others, only the j
    where ``neighbours[j]`` is True. Rows stay sorted."""
    keep = neighbours[nbrs.indices] & np.repeat(rows, np.diff(nbrs.offsets))
    kept = np.concatenate(([0], np.cumsum(keep, dtype=np.int64)))
    return fk.Neighbours(np.ascontiguousarray(kept[nbrs.offsets]), np.ascontiguousarray(nbrs.indices[keep]),
                         nbrs.radius)


def leading_rows(nbrs: fk.Neighbours, count: int) -> fk.Neighbours:
    """``nbrs`` with the rows from ``count`` on left empty. The pairs of the first ``count`` rows are
    the first entries of the CSR arrays, so that the indices are a view of those of ``nbrs``."""
    end = nbrs.offsets[count]
    offsets = nbrs.offsets.copy()
    offsets[count + 1:] = end
    return fk.Neighbours(offsets, nbrs.indices[:end], nbrs.radius)


def within_rings(nbrs: fk.Neighbours, seeds: np.ndarray, rings: int) -> np.ndarray:
    """The particles at most ``rings`` neighbour hops from one where ``seeds`` is True."""
    reached = seeds.copy()
    rows = np.repeat(np.arange(nbrs.n), np.diff(nbrs.offsets))
    for _ in range(rings):
        reached[rows[reached[nbrs.indices]]] = True
    return reached


@dataclass(frozen=True)
class NeighbourLists:
    """The lists of one step: ``wide`` over all particles for the Laplacian radius, ``near`` over
    all particles and ``pressure`` over the pressure particles for the shorter radius of the
    number density and the gradient (a list cut to the radius an operator uses saves it from
    visiting the pairs it would discard: about 3 in 4 at re = 2.1 l0 against 4.0 l0), and
    ``fluid_wide``, ``wide`` with the rows of the solids left empty, for the terms that move the fluid
    alone (the viscous term of the prediction)."""

    wide: fk.Neighbours
    near: fk.Neighbours
    pressure: fk.Neighbours
    fluid_wide: fk.Neighbours


class NeighbourCache:
    """A Verlet list: one CSR list of radius re + skin serves every step until some particle
    has moved half the skin since it was built. Operators cut each pair at their own re and rows
    are in ascending order, so results are bitwise the same whenever the list is rebuilt."""

    settings: ClassVar[tuple[Setting, ...]] = (
        Setting("neighbour_skin_over_l0", 0.5,
                "extra radius of the neighbour list in l0, so that one list serves several steps (rebuilt once a "
                "particle has moved half of it); results do not depend on it", 0.0, 2.0),
    )

    def __init__(self, wide_radius: float, near_radius: float, skin: float, n_pressure: int, n_fluid: int):
        self.wide_radius = wide_radius
        self.near_radius = near_radius
        self.skin = skin
        self.n_pressure = n_pressure
        self.n_fluid = n_fluid
        self._lists: NeighbourLists | None = None
        self._anchor: np.ndarray | None = None

    def get(self, pos: np.ndarray) -> tuple[NeighbourLists, bool]:
        """(the lists for these positions, rebuilt?)."""
        if self._lists is not None and not self._moved_too_far(pos):
            return self._lists, False
        wide = fk.neighbours(pos, self.wide_radius + self.skin, self._room())
        near_radius = self.near_radius + self.skin
        near = fk.sublist(pos, wide, near_radius) if near_radius < wide.radius else wide
        self._lists = NeighbourLists(wide, near, fk.sublist(pos, near, near_radius, self.n_pressure),
                                     leading_rows(wide, self.n_fluid))
        self._anchor = pos.copy()
        return self._lists, True

    def _room(self) -> np.ndarray | None:
        """The room of each row of the next wide list, for a search in one pass: the rows of the last
        list and an eighth more (a row that outgrows it costs the search a second pass)."""
        if self._lists is None:
            return None
        rows = np.diff(self._lists.wide.offsets)
        return rows + rows // 8 + 2

    def _moved_too_far(self, pos: np.ndarray) -> bool:
        displacement2 = ((pos - self._anchor) ** 2).sum(axis=1).max(initial=0.0)
        return bool(displacement2 > (0.5 * self.skin) ** 2)

    def fresh(self) -> NeighbourCache:
        return NeighbourCache(self.wide_radius, self.near_radius, self.skin, self.n_pressure, self.n_fluid)
