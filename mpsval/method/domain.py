"""The state check after every step: a state that is no longer finite stops the run, and a fluid
particle that leaves the case's domain stops it or is deactivated, as the case's on_leave says."""

from __future__ import annotations

import numpy as np

from mpsval.cases import ON_LEAVE


class SimulationError(RuntimeError):
    """The run cannot continue (NaN, particles leaving the domain, PPE failure)."""

    def __init__(self, message: str, step: int, time: float):
        self.step = step
        self.time = time
        super().__init__(f"step {step}, t = {time:.6g} s: {message}")


class DomainGuard:
    """The domain [x0, x1] x [z0, z1] (or x [y0, y1] between them in 3-D; ``bounds`` as the case's
    domain_bounds()) and what happens to a fluid particle outside it: with
    ``on_leave = stop`` the run stops; with ``deactivate`` the particle stays frozen where it left,
    with no velocity and no pressure, and takes no further part in the flow."""

    def __init__(self, bounds, on_leave: str, n_fluid: int, dim: int):
        if on_leave not in ON_LEAVE:
            raise ValueError(f"on_leave = {on_leave!r}; choose one of {', '.join(ON_LEAVE)}")
        self.bounds = np.array(bounds, dtype=np.float64)
        self.stops = on_leave == "stop"
        self.inactive = np.zeros(n_fluid, dtype=bool)
        self.frozen_pos = np.zeros((n_fluid, dim))

    def check(self, particles, step: int, time: float) -> None:
        """After a step: refreezes the inactive particles, then refuses a state with NaN or Inf and
        handles the particles that left (SimulationError where the run must stop)."""
        nf, inactive = len(self.inactive), self.inactive
        if inactive.any():
            particles.pos[:nf][inactive] = self.frozen_pos[inactive]
            particles.vel[:nf][inactive] = 0.0
            particles.p[:nf][inactive] = 0.0
        moving = particles.pos[:nf]
        if not (np.isfinite(moving).all() and np.isfinite(particles.vel).all() and np.isfinite(particles.p).all()):
            raise SimulationError("the state contains NaN or Inf (unstable: try a smaller courant or dt_max)", step, time)
        dim = len(self.bounds) // 2
        low, high = self.bounds[:dim], self.bounds[dim:]
        outside = ((moving < low) | (moving > high)).any(axis=1) & ~inactive
        if not outside.any():
            return
        if self.stops:
            extent = " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(low, high, strict=True))
            raise SimulationError(f"{int(outside.sum())} fluid particle(s) left the domain "
                                  f"{extent} m (first: id {int(particles.ids[:nf][outside][0])}); "
                                  "try a smaller courant number, a larger domain or on_leave = deactivate", step, time)
        inactive |= outside
        self.frozen_pos[outside] = moving[outside]
        particles.vel[:nf][outside] = 0.0
        particles.p[:nf][outside] = 0.0
