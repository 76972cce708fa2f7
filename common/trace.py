"""A decimated, preallocated trace of a station's signals, saved as ``.npz`` at exit."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class Trace:
    """Columns of fixed width recorded every ``every`` ticks into preallocated arrays."""

    def __init__(self, columns: dict[str, int], every: int, capacity: int) -> None:
        if every < 1 or capacity < 1:
            raise ValueError(f"every and capacity must be >= 1, got {every}, {capacity}")
        self.every = every
        self.capacity = capacity
        self.data = {name: np.zeros((capacity, width)) for name, width in columns.items()}
        self.n = 0
        self._tick = 0

    def due(self) -> bool:
        """Advance the tick counter; True on the ticks that are recorded (and room is left)."""
        due = self._tick % self.every == 0 and self.n < self.capacity
        self._tick += 1
        return due

    def record(self, **values) -> None:
        i = self.n
        for name, value in values.items():
            self.data[name][i] = value
        self.n += 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            name: col[: self.n].squeeze(axis=1) if col.shape[1] == 1 else col[: self.n]
            for name, col in self.data.items()
        }

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, **self.arrays())
