"""The recurrent network: a stack of LSTM (or GRU, or plain tanh RNN) layers, batch first, and an optional
linear output layer at every time step.

``Recurrent(kind, inputs, hidden, layers, outputs)`` maps (batch, time, inputs) and a state to
(batch, time, outputs, or hidden without an output layer) and the state after the last step. The state
is a tuple of (layers, batch, hidden) tensors whatever the kind, (h, c) for the LSTM and (h,) for the
others, so that callers carry, cut (``detach``), stack or reset it alike; None is the zero state.
Units are the caller's (its normalised inputs and targets). Used by:

- heart prediction (seed 001): the LSTM 2 × 600 with its output layer, its state carried from sample to
  sample (``heart.networks``);
- path learning (seed 000): one layer kind of :class:`~palpation_ros.learning.models.SequenceNet`,
  without an output layer (the net's own ``out`` follows), streamed in window lanes.

The torch layer is created before the output layer, as both callers created theirs, so a seed gives the
same initial weights as before.
"""
from __future__ import annotations

import torch
from torch import nn

LAYERS = {"lstm": nn.LSTM, "gru": nn.GRU, "rnn": nn.RNN}
KINDS = tuple(LAYERS)


class Recurrent(nn.Module):
    """(batch, time, inputs), state → (batch, time, outputs or hidden), state; see the module doc."""

    def __init__(self, kind: str, inputs: int, hidden: int, layers: int = 1, outputs: int | None = None):
        super().__init__()
        if kind not in LAYERS:
            raise ValueError(f"unknown recurrent kind '{kind}'; choose one of {', '.join(KINDS)}")
        self.kind = kind
        self.rnn = LAYERS[kind](inputs, hidden, layers, batch_first=True)
        self.head = nn.Linear(hidden, outputs) if outputs is not None else None

    def forward(self, x: torch.Tensor, state: tuple[torch.Tensor, ...] | None = None):
        if state is not None and self.kind != "lstm":
            state = state[0]
        y, state = self.rnn(x, state)
        return (y if self.head is None else self.head(y)), (state if self.kind == "lstm" else (state,))

    def zero_state(self, batch: int) -> tuple[torch.Tensor, ...]:
        """The state before the first sample, as tensors to write into (a lane restarted in place)."""
        shape = (self.rnn.num_layers, batch, self.rnn.hidden_size)
        return tuple(torch.zeros(shape) for _ in range(2 if self.kind == "lstm" else 1))

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # The shipped path models (models/path_gru.pt) were saved when the net held the torch layer itself
        # in this module's place: their layer weights are named one level up.
        for name in self.rnn.state_dict():
            if prefix + name in state_dict:
                state_dict[f"{prefix}rnn.{name}"] = state_dict.pop(prefix + name)
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
