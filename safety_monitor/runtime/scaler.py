"""Min-max scaling of window features to [0, 1], fitted on training windows only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MinMaxScaler:
    minimum: np.ndarray  # (F,)
    maximum: np.ndarray  # (F,)

    @classmethod
    def fit(cls, x: np.ndarray) -> MinMaxScaler:
        flat = x.reshape(-1, x.shape[-1])
        return cls(flat.min(axis=0).astype(np.float32), flat.max(axis=0).astype(np.float32))

    @property
    def span(self) -> np.ndarray:
        """max - min, 1 where a feature is constant (float32)."""
        return np.where(self.maximum > self.minimum, self.maximum - self.minimum, 1.0).astype(np.float32)

    def transform(self, x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, dtype=np.float32) - self.minimum) / self.span).astype(np.float32)

    def to_json(self) -> dict[str, list[float]]:
        return {"min": self.minimum.tolist(), "max": self.maximum.tolist()}

    @classmethod
    def from_json(cls, data: dict[str, list[float]]) -> MinMaxScaler:
        return cls(np.array(data["min"], dtype=np.float32), np.array(data["max"], dtype=np.float32))
