"""A trained path model: positions in, the next positions out; teacher-forced and free-running.

``PathModel`` wraps a :class:`~palpation_ros.learning.models.PathNet` with the normalisation it was
trained with. ``rollout`` is seed 000's real-time generation: start from the first ``window``
samples of a path, predict the next sample from the last ``window`` ones, append it, and go on, so
every prediction after the first window is made from earlier predictions only. It is streamed one
sample at a time with the same outputs as the windowed computation (``SequenceNet.stream``: a TCN
whose receptive field fits in the window, or the recurrent models with one lane of state per
window start); only a TCN with a wider receptive field recomputes each window.

Model files (``training.save_model_file``) hold only tensors, numbers and strings, so
``torch.load(weights_only=True)`` reads them; :func:`load_model_file` rebuilds the networks.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from palpation_ros.config import FileFormatError, require_zip_archive
from palpation_ros.learning.dataset import DEFAULT_PHANTOM
from palpation_ros.learning.models import PathNet

FORMAT = "palpation_ros.path_model/1"
ROLLOUT_MARGIN_M = 0.005


@dataclasses.dataclass
class PathModel:
    """``norm``: (3,) arrays ``mean_m``, ``std_m`` (positions), ``step_std_m`` (the predicted step
    to the next sample) and ``low_m``, ``high_m`` (the range of the training positions).
    ``progress_samples``: the net also reads sample index / progress_samples (0: it does not)."""

    name: str
    net: PathNet
    norm: dict[str, np.ndarray]
    window: int               # samples in (and out)
    period_s: float           # sample period of the paths it was trained on
    progress_samples: float = 0.0

    @property
    def mean_m(self) -> np.ndarray:
        return self.norm["mean_m"]

    @property
    def std_m(self) -> np.ndarray:
        return self.norm["std_m"]

    @property
    def step_std_m(self) -> np.ndarray:
        return self.norm["step_std_m"]

    def _bounded(self, xyz_m: np.ndarray) -> np.ndarray:
        """Generated positions kept within ``ROLLOUT_MARGIN_M`` of the training range: the path
        stays over the phantom even if the model is given a start it has never seen."""
        return np.clip(xyz_m, self.norm["low_m"] - ROLLOUT_MARGIN_M, self.norm["high_m"] + ROLLOUT_MARGIN_M)

    def features(self, xyz_m: np.ndarray, index: np.ndarray) -> torch.Tensor:
        """What the net reads: (B, T, 3) positions normalised, and the progress of each sample
        (``index``: its sample index from the path's start, broadcast to (B, T)) when it uses it."""
        x = (np.asarray(xyz_m, float) - self.mean_m) / self.std_m
        if self.progress_samples:
            progress = np.broadcast_to(np.asarray(index, float) / self.progress_samples, x.shape[:-1])
            x = np.concatenate([x, progress[..., None]], axis=-1)
        return torch.from_numpy(x.astype(np.float32))

    def _next_steps(self, xyz_m: np.ndarray, index: np.ndarray) -> np.ndarray:
        """(B, T, 3) positions → (B, T, 3) predicted steps to each next sample (m)."""
        with torch.inference_mode():
            return self.net(self.features(xyz_m, index)).numpy().astype(float) * self.step_std_m

    def teacher_forced(self, xyz_m: np.ndarray) -> np.ndarray:
        """The seed's test phase: each sample from ``window`` on predicted from the true ``window``
        samples before it; (N − window, 3) m for a (N, 3) path."""
        xyz_m = np.asarray(xyz_m, float)
        w = self.window
        if len(xyz_m) <= w:
            raise ValueError(f"a path of {len(xyz_m)} samples is too short for the model's window of {w}")
        index = np.arange(len(xyz_m) - w)[:, None] + np.arange(w)[None, :]
        windows = xyz_m[index]
        out = np.concatenate([self._next_steps(windows[i:i + 512], index[i:i + 512])[:, -1]
                              for i in range(0, len(windows), 512)])
        return windows[:, -1] + out

    def rollout(self, first_window_m: np.ndarray, n_points: int) -> np.ndarray:
        """The whole path of ``n_points`` samples (m, same frame as the input) from its first window:
        the given (window, 3) samples, then one predicted sample at a time from the last ``window``.
        A (B, window, 3) input rolls out B paths at once."""
        first = np.asarray(first_window_m, float)
        single = first.ndim == 2
        first = first[None] if single else first
        if first.shape[1:] != (self.window, 3) or not np.all(np.isfinite(first)):
            raise ValueError(f"the first window must be {self.window} finite x, y, z samples, got shape "
                             f"{first.shape[1:] if first.ndim == 3 else first.shape}")
        if n_points < self.window:
            raise ValueError(f"n_points must be at least the window of {self.window}, got {n_points}")
        path = np.empty((first.shape[0], n_points, 3))
        path[:, :self.window] = first
        field = self.net.receptive_field
        if field is None or field <= self.window:  # recurrent, or a TCN that fits in the window
            self._stream(path)
        else:
            for t in range(self.window, n_points):
                recent = path[:, t - self.window:t]
                path[:, t] = self._bounded(recent[:, -1] + self._next_steps(recent, np.arange(t - self.window, t))[:, -1])
        return path[0] if single else path

    def _stream(self, path: np.ndarray) -> None:
        """Fill path[:, window:] one sample at a time through the streamed network."""
        step = self.net.stream(path.shape[0], self.window)
        with torch.inference_mode():
            for t in range(path.shape[1] - 1):
                move = step(self.features(path[:, t], t)).numpy().astype(float) * self.step_std_m
                if t + 1 >= self.window:  # positions accumulate in float64, in path
                    path[:, t + 1] = self._bounded(path[:, t] + move)


def _numpy(value) -> np.ndarray:
    return value.numpy().astype(float) if isinstance(value, torch.Tensor) else np.asarray(value, float)


def load_model_file(path: str | Path) -> tuple[dict[str, PathModel], dict]:
    """The models of a file (name → PathModel) and its metadata (config, data hash, demonstrations)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file {path} does not exist")
    require_zip_archive(path, "a path model file")  # torch.save writes a zip archive
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for a corrupt file, with pages of advice
        first_sentence = str(err).strip().split("\n", 1)[0].split(". ", 1)[0]
        raise FileFormatError(f"{path}: not a readable path model file "
                              f"({type(err).__name__}: {first_sentence})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path}: not a path model file (format {blob.get('format') if isinstance(blob, dict) else None!r},"
                         f" expected {FORMAT!r})")
    norm, config = blob["normalisation"], blob["config"]
    models = {}
    for name, entry in blob["models"].items():
        net = PathNet(entry["kind"], config["layout"], config["hidden_units"], config["tcn_kernel_size"],
                      tuple(config["tcn_dilations"]), config["progress"])
        net.load_state_dict(entry["state"])
        net.eval()
        models[name] = PathModel(name, net, {k: _numpy(v) for k, v in norm.items()},
                                 int(blob["dataset"]["window_in"]), float(blob["dataset"]["sample_period_s"]),
                                 float(blob["path_points"]) if config["progress"] else 0.0)
    return models, blob


def model_phantom(blob: dict) -> str:
    """The phantom a model file's demonstrations were made on: its frame (files before the key: the block)."""
    return str(blob.get("phantom") or DEFAULT_PHANTOM)


def load_path_model(path: str | Path, name: str | None = None) -> PathModel:
    """One model of a file: ``name``, or the file's only (or first) model when None."""
    return _pick(load_model_file(path)[0], name, path)


def _pick(models: dict[str, PathModel], name: str | None, path) -> PathModel:
    if name is None:
        return next(iter(models.values()))
    if name not in models:
        raise ValueError(f"{path}: no model '{name}' (it holds {', '.join(models)})")
    return models[name]


def generate_path(model_file: str | Path, first_window_m: np.ndarray, n_points: int | None = None,
                  name: str | None = None) -> tuple[np.ndarray, float]:
    """Load a model file and roll out a whole path (phantom frame, m) from its first window.

    ``n_points`` defaults to the mean length of the file's training demonstrations. Returns the
    (n_points, 3) path and its sample period (s).
    """
    models, blob = load_model_file(model_file)
    model = _pick(models, name, model_file)
    n = int(n_points or blob["path_points"])
    return model.rollout(first_window_m, n), model.period_s


def first_window_from_poses(times_s: np.ndarray, positions_world_m: np.ndarray, phantom, window: int,
                            period_s: float) -> np.ndarray:
    """The last ``window`` samples, ``period_s`` apart and ending at the latest pose, of a stream of
    tool positions (world frame) in ``phantom``'s frame: the first window of a path to roll out
    from the follower's current approach. ValueError when the stream is too short."""
    times_s = np.asarray(times_s, float)
    positions = np.asarray(positions_world_m, float).reshape(-1, 3)
    span = (window - 1) * period_s
    if len(times_s) < 2 or times_s[-1] - times_s[0] < span:
        covered = times_s[-1] - times_s[0] if len(times_s) else 0.0
        raise ValueError(f"the pose stream covers {covered:.2f} s; a first window of {window} samples "
                         f"{period_s} s apart needs {span:.2f} s")
    order = np.argsort(times_s, kind="stable")
    times_s, local = times_s[order], phantom.to_phantom(positions[order])
    grid = times_s[-1] - span + np.arange(window) * period_s
    return np.stack([np.interp(grid, times_s, local[:, k]) for k in range(3)], axis=1)
