"""The collision model of the original MPS codes (Koshizuka & Oka 1996 family; not part of Gotoh &
Khayyer 2008): approaching pairs closer than the collision distance exchange momentum with
restitution e, and the position moves with the velocity change.
"""

from __future__ import annotations

from mpsval.kernels import compiled as fk
from mpsval.method.settings import Setting
from mpsval.method.stages.base import Concern


class Collision(Concern):
    """The collision model, after the prediction."""

    option = "collision"
    default = True
    doc = ("the collision model of the original MPS codes: without it the free-surface particles of the presets "
           "that hold p = 0 there close in with no repulsion")

    def collide(self, pos, vel, kind, nbrs: fk.Neighbours, dt: float, n_fluid: int) -> None:
        """The fluid rows of ``pos`` and ``vel``, in place."""
        raise NotImplementedError


class NoCollision(Collision, value=False):
    """No collision model."""

    def collide(self, pos, vel, kind, nbrs, dt, n_fluid):
        return None


class PairCollision(Collision, value=True):
    """Pairs within the collision distance that approach exchange momentum with restitution e."""

    settings = (
        Setting("collision_distance_over_l0", 0.8,
                "collision distance in l0 (0.5 in many codes let the cmps-hs dam break at dx = 10 mm throw a particle "
                "out)", 0.0, 1.0),
        Setting("restitution", 0.2, "coefficient of restitution e of the collision model", 0.0, 1.0),
    )

    def collide(self, pos, vel, kind, nbrs, dt, n_fluid):
        options = self.options
        change = fk.collision(pos, vel, kind, nbrs, options.collision_distance_over_l0 * self.lattice.l0,
                              options.restitution)
        vel[:n_fluid] += change[:n_fluid]
        pos[:n_fluid] += dt * change[:n_fluid]
