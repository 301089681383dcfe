"""The paper's 1D CNN (torch), for training: one Conv1d, max pooling, two fully connected layers.

Input (batch, window, features) -> Conv1d over time (filters, kernel) -> ReLU -> MaxPool1d(2) ->
flatten -> Linear(hidden) -> ReLU -> Linear(outputs). Outputs: 1 logit (critical fault
classifier), 3 logits (lead-time classifier) or 1 value (lead-time regressor).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from safety_monitor.runtime.cnn_config import CnnConfig

__all__ = ["Cnn1d", "CnnConfig"]


class Cnn1d(nn.Module):
    def __init__(self, config: CnnConfig) -> None:
        super().__init__()
        self.config = config
        self.conv = nn.Conv1d(config.features, config.filters, config.kernel)
        self.pool = nn.MaxPool1d(2)
        self.fc1 = nn.Linear(config.filters * config.pooled, config.hidden)
        self.fc2 = nn.Linear(config.hidden, config.outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.conv(x.transpose(1, 2)))
        h = self.pool(h).flatten(1)
        return self.fc2(torch.relu(self.fc1(h)))

    @classmethod
    def from_numpy(cls, config: CnnConfig, params: dict[str, np.ndarray]) -> Cnn1d:
        """A network of ``config`` holding ``params`` (as saved by :meth:`parameters_numpy`)."""
        net = cls(config)
        net.load_state_dict({k: torch.from_numpy(np.asarray(v, dtype=np.float32).copy()) for k, v in params.items()})
        return net

    def parameters_numpy(self) -> dict[str, np.ndarray]:
        return {k: v.detach().cpu().numpy().astype(np.float32) for k, v in self.state_dict().items()}
