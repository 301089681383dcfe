"""NumPy inference of :class:`safety_monitor.learning.cnn.Cnn1d`: the monitor runs without torch.

The convolution is one matrix product over an im2col view of the window; everything is float32
with preallocated buffers for the single-window case used online.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class NumpyCnn:
    """Forward pass of the 1D CNN from its parameters (names as in the torch state dict)."""

    def __init__(self, params: dict[str, np.ndarray], window: int) -> None:
        conv_w = np.asarray(params["conv.weight"], dtype=np.float32)  # (filters, features, kernel)
        self.filters, self.features, self.kernel = conv_w.shape
        self.window = window
        self.steps = window - self.kernel + 1
        self.pooled = self.steps // 2
        # (kernel * features, filters), matching the im2col layout [t0 f0..fn, t1 f0..fn, ...].
        self.conv_w = np.ascontiguousarray(conv_w.transpose(2, 1, 0).reshape(self.kernel * self.features, self.filters))
        self.conv_b = np.asarray(params["conv.bias"], dtype=np.float32)
        fc1_w = np.asarray(params["fc1.weight"], dtype=np.float32)  # (hidden, filters * pooled), channel-major
        hidden = fc1_w.shape[0]
        # Reorder fc1's inputs from torch's (filter, step) to (step, filter), the layout computed here.
        self.fc1_w = np.ascontiguousarray(
            fc1_w.reshape(hidden, self.filters, self.pooled)
            .transpose(2, 1, 0)
            .reshape(self.pooled * self.filters, hidden)
        )
        self.fc1_b = np.asarray(params["fc1.bias"], dtype=np.float32)
        self.fc2_w = np.ascontiguousarray(np.asarray(params["fc2.weight"], dtype=np.float32).T)
        self.fc2_b = np.asarray(params["fc2.bias"], dtype=np.float32)
        self.outputs = self.fc2_b.shape[0]
        # im2col of one window as a single gather: row t holds samples t .. t + kernel - 1.
        rows = np.arange(self.steps)[:, None] * self.features + np.arange(self.kernel * self.features)[None, :]
        self._im2col = rows

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x: (batch, window, features) -> (batch, outputs)."""
        x = np.asarray(x, dtype=np.float32)
        batch = x.shape[0]
        cols = np.lib.stride_tricks.sliding_window_view(x, self.kernel, axis=1)  # (b, steps, f, k)
        cols = cols.transpose(0, 1, 3, 2).reshape(batch, self.steps, self.kernel * self.features)
        h = cols @ self.conv_w + self.conv_b  # (b, steps, filters)
        np.maximum(h, 0.0, out=h)
        h = h[:, : 2 * self.pooled].reshape(batch, self.pooled, 2, self.filters).max(axis=2)
        h = h.reshape(batch, self.pooled * self.filters) @ self.fc1_w + self.fc1_b
        np.maximum(h, 0.0, out=h)
        return h @ self.fc2_w + self.fc2_b

    def one(self, window: np.ndarray) -> np.ndarray:
        """Single window (window, features) -> (outputs,), the online path."""
        if np.shape(window) != (self.window, self.features):  # ravel would read a longer one's oldest rows
            raise ValueError(f"window of shape {np.shape(window)}, the network reads ({self.window}, {self.features})")
        w = np.asarray(window, dtype=np.float32).ravel()
        h = w[self._im2col] @ self.conv_w + self.conv_b
        np.maximum(h, 0.0, out=h)
        h = h[: 2 * self.pooled].reshape(self.pooled, 2, self.filters).max(axis=1).ravel() @ self.fc1_w + self.fc1_b
        np.maximum(h, 0.0, out=h)
        return h @ self.fc2_w + self.fc2_b


def sigmoid(logits: np.ndarray) -> np.ndarray:
    """Logistic function in float64 (probabilities from the classifier's logits)."""
    return 1.0 / (1.0 + np.exp(-np.asarray(logits, dtype=np.float64)))


def fault_probability(params: dict[str, np.ndarray], x: np.ndarray) -> np.ndarray:
    """Critical-fault probability of each (scaled) window in x: (batch, window, features)."""
    return sigmoid(NumpyCnn(params, x.shape[1])(x)[:, 0])


_PARAMETERS = ("conv.weight", "conv.bias", "fc1.weight", "fc1.bias", "fc2.weight", "fc2.bias")


def merge_members(members: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """One CNN whose output is the mean of the members' outputs (an ensemble of same-shaped
    CNNs, K members of F filters and H hidden units each).

    The members' filters and hidden units sit side by side (K F filters, K H hidden units); the
    first fully connected layer is block-diagonal, so each member's hidden units see only its own
    filters; the second averages. The result is still one Conv1d, one max-pool and two fully
    connected layers with ReLU: :class:`NumpyCnn` runs it, and so does ``Cnn1d`` with
    ``filters=K F, hidden=K H``.
    """
    if not members:
        raise ValueError("merge_members needs at least one member")
    k = len(members)
    for n, m in enumerate(members):
        for key in _PARAMETERS:
            if key not in m:
                raise ValueError(f"ensemble member {n} has no {key}")
            if np.shape(m[key]) != np.shape(members[0][key]):
                raise ValueError(
                    f"ensemble members must share one architecture: member {n} {key} "
                    f"{np.shape(m[key])} != {np.shape(members[0][key])}"
                )
    fc1 = [np.asarray(m["fc1.weight"], dtype=np.float32) for m in members]
    hidden, inputs = fc1[0].shape
    block = np.zeros((k * hidden, k * inputs), dtype=np.float32)
    for n, w in enumerate(fc1):
        # Torch flattens the pooled map filter-major, so member n's inputs are one contiguous run.
        block[n * hidden : (n + 1) * hidden, n * inputs : (n + 1) * inputs] = w
    return {
        "conv.weight": np.concatenate([m["conv.weight"] for m in members], axis=0).astype(np.float32),
        "conv.bias": np.concatenate([m["conv.bias"] for m in members]).astype(np.float32),
        "fc1.weight": block,
        "fc1.bias": np.concatenate([m["fc1.bias"] for m in members]).astype(np.float32),
        "fc2.weight": (np.concatenate([m["fc2.weight"] for m in members], axis=1) / k).astype(np.float32),
        "fc2.bias": np.mean([m["fc2.bias"] for m in members], axis=0).astype(np.float32),
    }
