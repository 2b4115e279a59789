"""When a run writes a snapshot: at output times, or every so many steps."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mpsval.kernels import compiled as fk

if TYPE_CHECKING:
    from mpsval.method.step import Simulation


class OutputSchedule:
    """Snapshots at the first step at or after each multiple of the output interval."""

    def __init__(self, interval: float, next_time: float | None = None):
        self.interval = fk.positive("output_interval", interval)
        self.next_time = interval if next_time is None else next_time
        #: (step, output time) of the last snapshot found due: the time it was due for
        self.last_due: tuple[int, float] | None = None

    def due(self, sim: Simulation) -> bool:
        time = sim.time
        if time < self.next_time * (1.0 - 1e-9):
            return False
        self.last_due = (sim.step_index, self.next_time)
        while self.next_time <= time * (1.0 + 1e-9):
            self.next_time += self.interval
        return True


class StepSchedule:
    """Snapshots every ``every`` steps."""

    def __init__(self, every: int):
        if int(every) < 1:
            raise ValueError(f"snapshot_every must be at least 1, got {every!r}")
        self.every = int(every)

    def due(self, sim: Simulation) -> bool:
        return sim.step_index % self.every == 0
