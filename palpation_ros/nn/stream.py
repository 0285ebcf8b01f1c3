"""Step-at-a-time inference of a :class:`~palpation_ros.nn.tcn.TCN` (numpy).

``TCNStream(tcn, batch).step(x)`` takes the (batch, inputs) sample at the next time step and returns
what ``tcn.forward`` gives at that step of the whole sequence (eval mode: dropout off). Each
convolution keeps a ring buffer of its last (k − 1) d + 1 inputs, zeros at first as the causal
padding, and applies its kernel as one matrix product over the k taps it needs. One new sample
costs one pass over the layers instead of a whole window: in numpy, because at one sample a step
is a few small products, where torch's per-call overhead would dominate.

``dtype``: float64 by default (the heart predictor, 64 channels); float32 halves the cost of the
products at the path models' 150 channels, and is their own precision.
"""
from __future__ import annotations

import copy

import numpy as np
from torch import nn

from palpation_ros.nn.tcn import TCN


def _array(tensor, dtype) -> np.ndarray:
    return np.ascontiguousarray(tensor.detach().numpy(), dtype=dtype)


def _projection(conv, dtype) -> tuple[np.ndarray, np.ndarray] | None:
    """A 1 × 1 convolution as (weight transposed, bias), or None where there is none."""
    return None if conv is None else (_array(conv.weight[:, :, 0].T, dtype), _array(conv.bias, dtype))


class _Conv:
    """One causal dilated convolution's kernel, rearranged for the ring buffer."""

    def __init__(self, conv, dtype):
        k, d = conv.kernel_size[0], conv.dilation[0]
        self.length = (k - 1) * d + 1
        # C_out × C_in × k → (k · C_in) × C_out, tap-major as the gathered taps; tap j sees lag (k − 1 − j) d
        self.weight = _array(conv.weight.permute(2, 1, 0).reshape(k * conv.in_channels, -1), dtype)
        self.bias = _array(conv.bias, dtype)
        self.channels_in = conv.in_channels
        # taps[pos]: the buffer rows of lags (k − 1) d … 0 when the newest input is in row pos
        self.taps = np.array([[(pos - (k - 1 - j) * d) % self.length for j in range(k)]
                              for pos in range(self.length)])

    def __call__(self, h: np.ndarray, buffer: np.ndarray, pos: int) -> np.ndarray:
        buffer[:, pos] = h
        return buffer[:, self.taps[pos]].reshape(len(h), -1) @ self.weight + self.bias


class TCNStream:
    """See the module doc; ``count`` is the samples stepped since the start (or ``reset``)."""

    def __init__(self, tcn: TCN, batch: int = 1, dtype=np.float64):
        self.batch, self.dtype = batch, dtype
        self.relu_after_sum = tcn.config.relu_after_sum
        self.inp, self.out = _projection(tcn.inp, dtype), _projection(tcn.out, dtype)
        self.blocks = [([_Conv(conv, dtype) for conv in block.convs],
                        _projection(block.skip if isinstance(block.skip, nn.Conv1d) else None, dtype))
                       for block in tcn.blocks]
        self.reset()

    def reset(self) -> None:
        """Back to the start of a sequence (all history zero)."""
        self.buffers = [[np.zeros((self.batch, conv.length, conv.channels_in), self.dtype) for conv in convs]
                        for convs, _ in self.blocks]
        self.count = 0

    def copy(self) -> "TCNStream":
        """An independent stream from the same state (to look ahead without disturbing this one)."""
        other = copy.copy(self)
        other.buffers = [[b.copy() for b in block] for block in self.buffers]
        return other

    def step(self, x) -> np.ndarray:
        h = np.asarray(x, dtype=self.dtype).reshape(self.batch, -1)
        if self.inp is not None:
            h = h @ self.inp[0] + self.inp[1]
        for (convs, skip), buffers in zip(self.blocks, self.buffers):
            y = h
            for conv, buffer in zip(convs, buffers):
                y = np.maximum(conv(y, buffer, self.count % conv.length), 0.0)
            y = y + (h if skip is None else h @ skip[0] + skip[1])
            h = np.maximum(y, 0.0) if self.relu_after_sum else y
        self.count += 1
        return h if self.out is None else h @ self.out[0] + self.out[1]
