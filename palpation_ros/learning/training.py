"""Seeded training of the path models and the model file.

Seed 000's recipe: Adam (learning rate 1e-3), 15 epochs, mean absolute error, on windows of 50
samples (the shared loop, ``palpation_ros.nn.training.fit``); here the loss is on the normalised
step to the next sample at every step of the window (see ``models.py``). Positions are normalised
by the training set's mean and standard deviation per coordinate, steps by their own standard
deviation.

Noise on the inputs: a free-running rollout feeds the model its own slightly wrong positions, which
a model trained only on clean demonstrations has never seen, and the errors grow without bound (a
TCN trained without noise stalls after two strokes). So each training window gets white noise
(``input_noise_m`` per sample), optionally shifted by a random offset too (``input_offset_noise_m``,
one per window and coordinate; off in config/learning.yaml, which says why), and the target stays
the step from the noisy position to the true next one: the model learns to steer back onto the
demonstrations.

The model file (``torch.save`` of plain tensors, numbers and strings, read back with
``torch.load(weights_only=True)``) holds every trained network's weights, the training and dataset
configuration, the normalisation, the SHA-256 of the training data, the demonstrations on each side
of the split and the mean path length (what a rollout generates by default).
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from palpation_ros.config import check_positive, from_params, node_params
from palpation_ros.learning.dataset import DEFAULT_PHANTOM, DatasetConfig, Demonstration, data_hash, windows
from palpation_ros.learning.demonstrations import learning_params
from palpation_ros.learning.models import KINDS, LAYOUTS, PathNet
from palpation_ros.learning.path import FORMAT, PathModel
from palpation_ros.nn.training import fit


@dataclasses.dataclass(frozen=True)
class TrainingConfig:
    """The ``training`` section of config/learning.yaml."""

    layout: str = "joint"
    progress: bool = True
    hidden_units: int = 150
    tcn_kernel_size: int = 2
    tcn_dilations: tuple = (1, 2, 4, 8)
    learning_rate: float = 1e-3
    epochs: int = 15
    batch_size: int = 64
    input_noise_m: float = 0.0003
    input_offset_noise_m: float = 0.0
    seed: int = 0
    threads: int = 1

    def __post_init__(self):
        if self.layout not in LAYOUTS:
            raise ValueError(f"TrainingConfig: layout must be one of {', '.join(LAYOUTS)}, got '{self.layout}'")
        check_positive("TrainingConfig", hidden_units=self.hidden_units, tcn_kernel_size=self.tcn_kernel_size,
                       learning_rate=self.learning_rate, epochs=self.epochs, batch_size=self.batch_size,
                       threads=self.threads)
        if self.input_noise_m < 0 or self.input_offset_noise_m < 0:
            raise ValueError("TrainingConfig: input_noise_m and input_offset_noise_m must be >= 0")

    @classmethod
    def from_params(cls, params: dict) -> "TrainingConfig":
        return from_params(cls, params, "training parameters")

    @classmethod
    def load(cls, path: str | Path | None = None, **overrides) -> "TrainingConfig":
        params = node_params(learning_params(path), "training")
        params.update({k: v for k, v in overrides.items() if v is not None})
        return cls.from_params(params)


@dataclasses.dataclass
class TrainedModels:
    models: dict[str, PathModel]
    training: TrainingConfig
    dataset: DatasetConfig
    data_hash: str
    train_demos: list[str]
    test_demos: list[str]
    path_points: int
    seconds: dict[str, float]  # training time per model (s)
    phantom: str = DEFAULT_PHANTOM  # the demonstrations' phantom: the frame the models learned in


def normalisation(train: list[Demonstration]) -> dict[str, np.ndarray]:
    """Mean and standard deviation of the positions and of the steps, and the positions' range (m)."""
    xyz = np.concatenate([d.xyz_m for d in train])
    steps = np.concatenate([np.diff(d.xyz_m, axis=0) for d in train])
    return {"mean_m": xyz.mean(axis=0), "std_m": xyz.std(axis=0) + 1e-9, "step_std_m": steps.std(axis=0) + 1e-9,
            "low_m": xyz.min(axis=0), "high_m": xyz.max(axis=0)}


def train(kinds: list[str], train_demos: list[Demonstration], test_demos: list[Demonstration],
          dataset: DatasetConfig, config: TrainingConfig, progress: bool = False) -> TrainedModels:
    """Train one network per kind on ``train_demos`` (each from the same seed); ``test_demos`` are
    only named in the result, for the evaluation to find them."""
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not kinds:
        raise ValueError(f"unknown model kind(s) {unknown or kinds}; choose from {', '.join(KINDS)} or all")
    phantoms = sorted({d.phantom for d in train_demos})
    if len(phantoms) > 1:
        raise ValueError(f"the training demonstrations are on several phantoms ({', '.join(phantoms)}): "
                         "train on one phantom's demonstrations (the path is learned in its frame)")
    torch.set_num_threads(config.threads)
    norm = normalisation(train_demos)
    path_points = int(round(np.mean([len(d.xyz_m) for d in train_demos])))
    step_std = torch.tensor(norm["step_std_m"], dtype=torch.float32)
    inputs, targets, index = windows(train_demos, dataset)
    inputs, targets = torch.from_numpy(inputs), torch.from_numpy(targets)
    # Only the normalisation is needed to build the features; the networks come later.
    features = PathModel("", None, norm, dataset.window_in, dataset.sample_period_s,
                         path_points if config.progress else 0.0).features
    batches = (len(inputs) + config.batch_size - 1) // config.batch_size
    models, seconds = {}, {}
    for kind in kinds:
        torch.manual_seed(config.seed)
        order = torch.Generator().manual_seed(config.seed)
        net = PathNet(kind, config.layout, config.hidden_units, config.tcn_kernel_size, tuple(config.tcn_dilations),
                      config.progress)
        loss_fn = torch.nn.L1Loss()
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=config.epochs * batches, unit="batch", desc=f"training {kind}")

        def epoch_losses(epoch: int):
            permutation = torch.randperm(len(inputs), generator=order)
            for b in range(batches):
                batch = permutation[b * config.batch_size:(b + 1) * config.batch_size]
                clean = inputs[batch]
                noisy = (clean + config.input_noise_m * torch.randn(clean.shape, generator=order)
                         + config.input_offset_noise_m * torch.randn((len(batch), 1, 3), generator=order))
                yield loss_fn(net(features(noisy.numpy(), index[batch.numpy()])), (targets[batch] - noisy) / step_std)
                if bar is not None:
                    bar.update(1)

        start = time.perf_counter()
        fit(net, torch.optim.Adam(net.parameters(), lr=config.learning_rate), epoch_losses, config.epochs,
            progress=None if bar is None else lambda epoch, mae: bar.set_postfix(epoch=epoch + 1, mae=f"{mae:.4f}"))
        if bar is not None:
            bar.close()
        seconds[kind] = time.perf_counter() - start
        models[kind] = PathModel(kind, net, norm, dataset.window_in, dataset.sample_period_s,
                                 path_points if config.progress else 0.0)
    return TrainedModels(models, config, dataset, data_hash(train_demos), [d.name for d in train_demos],
                         [d.name for d in test_demos], path_points, seconds, phantoms[0])


def _plain(config) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(config).items()}


def save_model_file(trained: TrainedModels, path: str | Path) -> Path:
    """Write the model file (see the module doc); the directory is created."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    some = next(iter(trained.models.values()))
    blob = {
        "format": FORMAT,
        "models": {name: {"kind": name, "state": {k: v.detach().clone() for k, v in m.net.state_dict().items()}}
                   for name, m in trained.models.items()},
        "config": _plain(trained.training),
        "dataset": _plain(trained.dataset),
        "normalisation": {key: torch.tensor(value, dtype=torch.float64) for key, value in some.norm.items()},
        "data_hash": trained.data_hash,
        "train_demos": list(trained.train_demos),
        "test_demos": list(trained.test_demos),
        "path_points": trained.path_points,
        "phantom": trained.phantom,
        "training_seconds": dict(trained.seconds),
    }
    torch.save(blob, path)
    return path
