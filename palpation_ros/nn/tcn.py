"""The temporal convolutional network, in the locuslab/TCN style (Bai, Kolter and Koltun, 2018).

A residual block holds ``convs_per_block`` causal dilated convolutions (left padding only, so output
t sees inputs <= t), each followed by ReLU and dropout, added to the block's input (through a 1 × 1
convolution when the width changes). Blocks take the dilations in turn. Two shapes are in use:

- path learning (seed 000, locuslab's block): two convolutions per block and a ReLU after the sum,
  ``relu(net(x) + skip(x))``: ``TCNConfig()``; receptive field 1 + 2 (k − 1) Σ d (31 for kernel 2);
- heart prediction (seed 001, Algorithm 3): a 1 × 1 input projection, blocks of one convolution and
  the plain sum, h ← h + drop(ReLU(conv h)), and a 1 × 1 output convolution: :func:`algorithm3`;
  receptive field 1 + (k − 1) Σ d (31 for kernel 3).

Parameter names (``blocks.i.net.j``, ``blocks.i.skip``, ``inp``, ``out``) are those the shipped path
models were saved with; layers are created in the order the heart model's were, so a seed gives the
same initial weights as before.
"""
from __future__ import annotations

import dataclasses

import torch
from torch import nn


@dataclasses.dataclass(frozen=True)
class TCNConfig:
    kernel_size: int = 2
    dilations: tuple = (1, 2, 4, 8)
    convs_per_block: int = 2        # locuslab: 2; Algorithm 3: 1
    relu_after_sum: bool = True     # locuslab: relu(net(x) + skip(x)); Algorithm 3: the plain sum
    input_projection: bool = False  # a 1 × 1 convolution to the width before the blocks (Algorithm 3)
    dropout: float = 0.0


def algorithm3(kernel_size: int, dilations, dropout: float) -> TCNConfig:
    """The heart paper's TCN (seed 001, Algorithm 3); give the TCN ``outputs`` for its output layer."""
    return TCNConfig(kernel_size, tuple(int(d) for d in dilations), convs_per_block=1, relu_after_sum=False,
                     input_projection=True, dropout=dropout)


class CausalConv1d(nn.Conv1d):
    """Conv1d padded on the left only."""

    def __init__(self, channels_in: int, channels_out: int, kernel_size: int, dilation: int):
        super().__init__(channels_in, channels_out, kernel_size, dilation=dilation)
        self.left_pad = (kernel_size - 1) * dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(nn.functional.pad(x, (self.left_pad, 0)))


class TemporalBlock(nn.Module):
    def __init__(self, channels_in: int, channels_out: int, dilation: int, config: TCNConfig):
        super().__init__()
        layers = []
        for i in range(config.convs_per_block):
            layers += [CausalConv1d(channels_in if i == 0 else channels_out, channels_out, config.kernel_size,
                                    dilation), nn.ReLU(), nn.Dropout(config.dropout)]
        self.net = nn.Sequential(*layers)
        self.skip = nn.Conv1d(channels_in, channels_out, 1) if channels_in != channels_out else nn.Identity()
        self.relu_after_sum = config.relu_after_sum

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.net(x) + self.skip(x)
        return torch.relu(h) if self.relu_after_sum else h

    @property
    def convs(self) -> list[CausalConv1d]:
        return [layer for layer in self.net if isinstance(layer, CausalConv1d)]


class TCN(nn.Module):
    """(batch, time, inputs) → (batch, time, channels, or ``outputs`` through a 1 × 1 output layer), causal."""

    def __init__(self, inputs: int, channels: int, config: TCNConfig = TCNConfig(), outputs: int | None = None):
        super().__init__()
        self.config = config
        self.inp = nn.Conv1d(inputs, channels, 1) if config.input_projection else None
        widths = [channels if config.input_projection else inputs] + [channels] * len(config.dilations)
        self.blocks = nn.Sequential(*(TemporalBlock(widths[i], widths[i + 1], int(d), config)
                                      for i, d in enumerate(config.dilations)))
        self.out = nn.Conv1d(channels, outputs, 1) if outputs is not None else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = x.transpose(1, 2)  # Conv1d wants (batch, channels, time)
        if self.inp is not None:
            h = self.inp(h)
        h = self.blocks(h)
        if self.out is not None:
            h = self.out(h)
        return h.transpose(1, 2)

    @property
    def receptive_field(self) -> int:
        c = self.config
        return 1 + c.convs_per_block * (c.kernel_size - 1) * sum(int(d) for d in c.dilations)
