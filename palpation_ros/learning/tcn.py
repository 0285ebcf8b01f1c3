"""A temporal convolutional network in the locuslab/TCN style (Bai, Kolter and Koltun, 2018).

Each residual block holds two causal dilated convolutions (left padding, so output t sees inputs
<= t), each followed by ReLU and dropout, plus a 1 × 1 convolution on the skip path when the width
changes. Blocks double their dilation (1, 2, 4, 8 by default); with kernel k and dilations d_i the
receptive field is 1 + 2 (k − 1) Σ d_i samples (31 for the seed's kernel 2).

``TCN.stream`` computes the same outputs one time step at a time, keeping each convolution's last
(k − 1) d + 1 inputs (zeros at first, as the left padding): a free-running rollout then costs one
step per sample instead of a whole window.
"""
from __future__ import annotations

from collections import deque

import torch
from torch import nn


class CausalConv1d(nn.Conv1d):
    """Conv1d padded on the left only."""

    def __init__(self, channels_in: int, channels_out: int, kernel_size: int, dilation: int):
        super().__init__(channels_in, channels_out, kernel_size, dilation=dilation)
        self.left_pad = (kernel_size - 1) * dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(nn.functional.pad(x, (self.left_pad, 0)))


class TemporalBlock(nn.Module):
    def __init__(self, channels_in: int, channels_out: int, kernel_size: int, dilation: int, dropout: float):
        super().__init__()
        self.net = nn.Sequential(
            CausalConv1d(channels_in, channels_out, kernel_size, dilation), nn.ReLU(), nn.Dropout(dropout),
            CausalConv1d(channels_out, channels_out, kernel_size, dilation), nn.ReLU(), nn.Dropout(dropout))
        self.skip = nn.Conv1d(channels_in, channels_out, 1) if channels_in != channels_out else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.net(x) + self.skip(x))

    @property
    def convs(self) -> tuple[CausalConv1d, CausalConv1d]:
        return self.net[0], self.net[3]


class TCN(nn.Module):
    """(batch, time, channels_in) -> (batch, time, channels), causal."""

    def __init__(self, channels_in: int, channels: int, kernel_size: int = 2, dilations=(1, 2, 4, 8),
                 dropout: float = 0.0):
        super().__init__()
        widths = [channels_in] + [channels] * len(dilations)
        self.blocks = nn.Sequential(*(TemporalBlock(widths[i], widths[i + 1], kernel_size, d, dropout)
                                      for i, d in enumerate(dilations)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.blocks(x.transpose(1, 2)).transpose(1, 2)

    @property
    def receptive_field(self) -> int:
        return 1 + sum(2 * conv.left_pad for block in self.blocks for conv in block.convs[:1])

    def stream(self, batch: int) -> "TCNStream":
        return TCNStream(self, batch)


class TCNStream:
    """``step(x)``: (batch, channels_in) at the next time step → (batch, channels), as ``TCN.forward``
    gives for that step of the whole sequence (eval mode: dropout off).

    Each convolution keeps its last (k − 1) d + 1 inputs in a deque and applies its kernel as one
    matrix product over the k taps it needs (the weights rearranged once)."""

    def __init__(self, tcn: TCN, batch: int):
        self.layers = []
        for block in tcn.blocks:
            convs = []
            for conv in block.convs:
                k = conv.kernel_size[0]
                weight = conv.weight.detach().permute(0, 2, 1).reshape(conv.out_channels, k * conv.in_channels)
                history = deque([torch.zeros(batch, conv.in_channels)] * (conv.left_pad + 1),
                                maxlen=conv.left_pad + 1)
                convs.append((weight, conv.bias.detach(), history, conv.dilation[0], k))
            self.layers.append((convs, block.skip))

    @staticmethod
    def _conv(x: torch.Tensor, weight, bias, history: deque, dilation: int, k: int) -> torch.Tensor:
        history.append(x)
        taps = torch.cat([history[j * dilation] for j in range(k)], dim=1)
        return nn.functional.linear(taps, weight, bias)

    def step(self, x: torch.Tensor) -> torch.Tensor:
        for (first, second), skip in self.layers:
            h = torch.relu(self._conv(x, *first))
            h = torch.relu(self._conv(h, *second))
            residual = x if isinstance(skip, nn.Identity) else skip(x[:, :, None])[:, :, 0]
            x = torch.relu(h + residual)
        return x
