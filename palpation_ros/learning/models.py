"""Path models (PyTorch): seed 000's per-coordinate networks and a joint x-y-z variant.

The seed's network, per coordinate: TimeDistributed Dense(150, ReLU) → an RNN, LSTM, GRU or TCN
layer of 150 units (TCN: kernel 2, dilations 1, 2, 4, 8; the layers are ``palpation_ros.nn``'s) →
TimeDistributed Dense(1); the Z model has two of each (``depth`` 2). Every layer is causal, so output t
sees inputs up to t only.

Layouts:
- ``per_coordinate`` (the seed): three networks, each reading and predicting its own coordinate;
  x is depth 1, y depth 1, z depth 2.
- ``joint`` (this project's variant): one network of the seed's x/y shape (depth 1) reading x, y and
  z together and predicting all three, so that, e.g., the shift along x can follow from the lift and
  return seen in y and z. Its TCN's receptive field (31 samples) fits in the 50-sample window, so
  a rollout can stream it one sample at a time with exactly the windowed outputs.

A network predicts, at each step t of its input window, the step to the next sample
(x[t + 1] − x[t], normalised); the path model turns that into positions. With ``progress`` it also
reads, beside the positions, how far along the path each sample is (sample index over the mean
demonstration length), which a free-running rollout knows exactly: it tells which stroke of the
demonstration the path is in when the positions alone would not.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from palpation_ros.nn.recurrent import KINDS as RECURRENT_KINDS, Recurrent
from palpation_ros.nn.stream import TCNStream
from palpation_ros.nn.tcn import TCN, TCNConfig

KINDS = ("tcn",) + RECURRENT_KINDS
LAYOUTS = ("joint", "per_coordinate")
COORDINATES = ("x", "y", "z")
SEED_DEPTHS = {"x": 1, "y": 1, "z": 2}


class SequenceNet(nn.Module):
    """[Dense(hidden, ReLU)] × depth → [sequence layer(hidden)] × depth → Dense(outputs), per time step."""

    def __init__(self, kind: str, inputs: int, outputs: int, hidden: int = 150, depth: int = 1,
                 tcn_kernel_size: int = 2, tcn_dilations=(1, 2, 4, 8)):
        super().__init__()
        if kind not in KINDS:
            raise ValueError(f"unknown model kind '{kind}'; choose one of {', '.join(KINDS)}")
        widths = [inputs] + [hidden] * depth
        self.dense = nn.Sequential(*(layer for i in range(depth)
                                     for layer in (nn.Linear(widths[i], hidden), nn.ReLU())))
        self.kind = kind
        if kind == "tcn":
            config = TCNConfig(tcn_kernel_size, tuple(tcn_dilations))  # locuslab's block
            self.sequence = nn.Sequential(*(TCN(hidden, hidden, config) for _ in range(depth)))
        else:
            self.sequence = Recurrent(kind, hidden, hidden, layers=depth)
        self.out = nn.Linear(hidden, outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.dense(x)
        h = self.sequence(h) if self.kind == "tcn" else self.sequence(h)[0]
        return self.out(h)

    @property
    def receptive_field(self) -> int | None:
        """Samples an output depends on (TCN); None for the recurrent kinds (the whole window)."""
        if self.kind != "tcn":
            return None
        return 1 + sum(tcn.receptive_field - 1 for tcn in self.sequence)

    def stream(self, batch: int, window: int):
        """A function of (batch, inputs) at the next time step → (batch, outputs): what ``forward``
        gives at the last step of the ``window`` samples ending there (zero state or padding before).

        TCN: one streamed step (exact while the receptive field fits in the window). Recurrent kinds:
        ``window`` lanes of state per path, one started afresh at each step, all advanced together
        by the new sample; the lane started ``window`` steps ago has read exactly the window."""
        if self.kind == "tcn":
            # In float32, the nets' own precision: at 150 channels float64 would double a rollout's time.
            streams = [TCNStream(tcn, batch, np.float32) for tcn in self.sequence]

            def step(x: torch.Tensor) -> torch.Tensor:
                h = self.dense(x).numpy()
                for s in streams:
                    h = s.step(h)
                return self.out(torch.from_numpy(h))
            return step
        rnn = self.sequence
        state = list(rnn.zero_state(batch * window))
        ticks = [0]

        def lanes(x: torch.Tensor) -> torch.Tensor:
            t = ticks[0]
            ticks[0] += 1
            for s in state:  # lane t mod window starts a new window with this sample
                s.view(s.shape[0], batch, window, -1)[:, :, t % window] = 0.0
            h = self.dense(x).repeat_interleave(window, dim=0)[:, None]  # (batch × window lanes, 1, hidden)
            out, state[:] = rnn(h, tuple(state))
            return self.out(out.view(batch, window, -1)[:, (t + 1) % window])
        return lanes


class PathNet(nn.Module):
    """(batch, time, 3 [+ 1 progress]) normalised positions → (batch, time, 3) normalised next steps."""

    def __init__(self, kind: str, layout: str = "joint", hidden: int = 150, tcn_kernel_size: int = 2,
                 tcn_dilations=(1, 2, 4, 8), progress: bool = False):
        super().__init__()
        if layout not in LAYOUTS:
            raise ValueError(f"unknown model layout '{layout}'; choose one of {', '.join(LAYOUTS)}")
        self.layout = layout
        extra = int(progress)
        self.inputs = 3 + extra
        options = dict(hidden=hidden, tcn_kernel_size=tcn_kernel_size, tcn_dilations=tcn_dilations)
        if layout == "joint":
            self.nets = nn.ModuleDict({"xyz": SequenceNet(kind, 3 + extra, 3, depth=1, **options)})
        else:
            self.nets = nn.ModuleDict({c: SequenceNet(kind, 1 + extra, 1, depth=SEED_DEPTHS[c], **options)
                                       for c in COORDINATES})

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.layout == "joint":
            return self.nets["xyz"](x)
        return torch.cat([self.nets[c](self._own(x, k)) for k, c in enumerate(COORDINATES)], dim=-1)

    @staticmethod
    def _own(x: torch.Tensor, k: int) -> torch.Tensor:
        """What coordinate k's network reads: its coordinate and the progress, if any."""
        return torch.cat([x[..., k:k + 1], x[..., 3:]], dim=-1)

    @property
    def receptive_field(self) -> int | None:
        fields = [net.receptive_field for net in self.nets.values()]
        return None if None in fields else max(fields)

    def stream(self, batch: int, window: int):
        """Step function (batch, 3 [+ 1]) → (batch, 3) at the next time step (``SequenceNet.stream``)."""
        steps = {name: net.stream(batch, window) for name, net in self.nets.items()}
        if self.layout == "joint":
            return steps["xyz"]
        return lambda x: torch.cat([steps[c](self._own(x, k)) for k, c in enumerate(COORDINATES)], dim=-1)
