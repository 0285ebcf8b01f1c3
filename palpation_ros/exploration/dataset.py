"""The palpation dataset format (NPZ) that ``palpation explore --dataset`` reads and ``--sim --save`` writes.

One ``.npz`` file (``numpy.savez``/``savez_compressed``), arrays:

=================  ===========  ==================================================================
field              shape/dtype  meaning
=================  ===========  ==================================================================
``X``              (N, T, K)    float: N palpations × T time samples × K taxels (one channel, e.g.
                                the normal force in N or normalised capacitance); finite, no NaN.
                                All palpations share T and K (resample them to a common T first).
``action``         (N,) int     the action (trajectory) id of each palpation: non-negative ints,
                   or (N,) str  or names (e.g. 'press_deep'); the report keeps them as given.
``label``          (N,) str     the class of each palpated site, e.g. '10mm', '5mm', 'none'.
``action_params``  (M, 6) float optional: row ``a`` = (A_rx rad, A_ry rad, A_z m, ω_rx, ω_ry, ω_z rad/s)
                                of action id ``a`` (so M > max(action)); 0 = parameter off.
                                Used for the accuracy-vs-active-parameters figure (seed Fig. 4b).
                                Integer action ids only (a row per id).
``rest_samples``   () int       optional: the first ``rest_samples`` samples of every palpation are
                                taken at rest, before contact. Raw counts with offsets that differ
                                from palpation to palpation need it: the analysis subtracts each
                                palpation's per-taxel median over them and drops them
                                (``without_baseline``). 0 or absent: X is used as it is.
=================  ===========  ==================================================================

Other arrays (e.g. ``site``, ``meta``) are allowed and ignored. A lab can export its own recordings
to this format and run the same analysis on them. ``load_dataset`` checks each field and raises a
``DatasetError`` (a ``ValueError``) naming the field that is missing or wrong.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from palpation_ros.config import require_zip_archive

PARAM_NAMES = ("A_rx", "A_ry", "A_z", "omega_rx", "omega_ry", "omega_z")


class DatasetError(ValueError):
    pass


@dataclasses.dataclass
class PalpationDataset:
    X: np.ndarray            # (N, T, K) float
    action: np.ndarray       # (N,) int or str
    label: np.ndarray        # (N,) str
    action_params: np.ndarray | None = None   # (M, 6) float
    extras: dict = dataclasses.field(default_factory=dict)
    rest_samples: int = 0    # leading samples of every palpation taken at rest (before contact)

    def __post_init__(self):
        validate(self.X, self.action, self.label, self.action_params, source="dataset")
        validate_rest_samples(self.rest_samples, self.X.shape[1], source="dataset")

    @property
    def classes(self) -> list[str]:
        return sorted(set(self.label.tolist()))

    @property
    def action_ids(self) -> list:
        """The distinct action ids, sorted: Python ints, or strings when the file names its actions."""
        return sorted(set(self.action.tolist()))

    def without_baseline(self, rest_samples: int | None = None) -> "PalpationDataset":
        """Each palpation minus its own per-taxel baseline: the median of its first ``rest_samples``
        samples (default: the dataset's own), which are then dropped. Right for raw sensor counts whose
        offset drifts between palpations; the median ignores a spike in the rest window."""
        n = self.rest_samples if rest_samples is None else int(rest_samples)
        validate_rest_samples(n, self.X.shape[1], source="--rest-samples")
        if n == 0:
            return self
        baseline = np.median(self.X[:, :n, :], axis=1, keepdims=True)
        return PalpationDataset(self.X[:, n:, :] - baseline, self.action, self.label, self.action_params,
                                self.extras)

    def select_classes(self, classes) -> "PalpationDataset":
        classes = list(classes)
        missing = [c for c in classes if c not in self.classes]
        if missing:
            raise DatasetError(f"--classes: no palpation labelled {missing}; the dataset has {self.classes}")
        if len(classes) < 2:
            raise DatasetError("--classes: give at least two classes to discriminate")
        keep = np.isin(self.label, classes)
        return PalpationDataset(self.X[keep], self.action[keep], self.label[keep], self.action_params,
                                rest_samples=self.rest_samples)

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        action = self.action.astype(str) if self.action.dtype.kind in "US" else self.action.astype(np.int64)
        arrays = {"X": self.X.astype(np.float32), "action": action, "label": self.label.astype(str)}
        if self.action_params is not None:
            arrays["action_params"] = self.action_params.astype(float)
        if self.rest_samples:
            arrays["rest_samples"] = np.int64(self.rest_samples)
        arrays.update(self.extras)
        np.savez_compressed(path, **arrays)
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def validate(X, action, label, action_params, source: str) -> None:
    def fail(field, message):
        raise DatasetError(f"{source}: field '{field}': {message}")

    if not isinstance(X, np.ndarray) or X.dtype.kind not in "fiu":
        fail("X", f"expected a float array (N, T, K), got dtype {getattr(X, 'dtype', type(X).__name__)}")
    if X.ndim != 3:
        fail("X", f"expected 3 dimensions (N palpations, T time samples, K taxels), got shape {X.shape}")
    if min(X.shape) < 1:
        fail("X", f"empty array, shape {X.shape}")
    if not np.all(np.isfinite(X)):
        bad = np.argwhere(~np.isfinite(X))[0]
        fail("X", f"{int(np.sum(~np.isfinite(X)))} NaN/Inf values (first at index {tuple(int(i) for i in bad)})")
    n = X.shape[0]

    def per_palpation(field, value, kinds, what):
        """One entry per palpation: a 1-D array of the given dtype kinds, as long as X."""
        if not isinstance(value, np.ndarray) or value.dtype.kind not in kinds:
            fail(field, f"expected {what} array (N,), got dtype {getattr(value, 'dtype', type(value).__name__)}")
        if value.ndim != 1:
            fail(field, f"expected 1 dimension (N,), got shape {value.shape}")
        if len(value) != n:
            fail(field, f"length {len(value)} does not match X's {n} palpations")

    per_palpation("action", action, "iuUS", "an integer or string")
    named = action.dtype.kind in "US"
    if named and any(not str(a).strip() for a in action.tolist()):
        fail("action", "an action name is empty")
    if not named and np.any(action < 0):
        fail("action", "action ids must be >= 0")
    per_palpation("label", label, "US", "a string")
    if len(set(label.tolist())) < 2:
        fail("label", f"needs at least two classes, got {sorted(set(label.tolist()))}")
    if action_params is not None:
        if named:
            fail("action_params", "needs integer action ids (row a = action a); the actions are named")
        if not isinstance(action_params, np.ndarray) or action_params.dtype.kind not in "fiu":
            fail("action_params", f"expected a float array (M, 6), got dtype {getattr(action_params, 'dtype', '?')}")
        if action_params.ndim != 2 or action_params.shape[1] != 6:
            fail("action_params", f"expected shape (M, 6) ({', '.join(PARAM_NAMES)}), got {action_params.shape}")
        if action_params.shape[0] <= int(action.max()):
            fail("action_params", f"{action_params.shape[0]} rows but action ids go up to {int(action.max())}")
        if not np.all(np.isfinite(action_params)):
            fail("action_params", "contains NaN/Inf")


def validate_rest_samples(rest_samples, time_samples: int, source: str) -> None:
    if not 0 <= rest_samples <= time_samples - 3:
        raise DatasetError(f"{source}: field 'rest_samples': {rest_samples} rest samples of {time_samples} leave "
                           "fewer than 3 to analyse (give 0 .. T - 3)")


def load_dataset(path) -> PalpationDataset:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"dataset file not found: {path}")
    require_zip_archive(path, "an NPZ file")  # else np.load would read a .npy or try unpickling
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as err:  # a truncated or corrupt zip
        raise DatasetError(f"{path}: not a readable NPZ file ({err})") from err
    with data:
        for field in ("X", "action", "label"):
            if field not in data.files:
                raise DatasetError(f"{path}: field '{field}' is missing (the file has {sorted(data.files)})")
        try:
            arrays = {k: data[k] for k in data.files}
        except ValueError as err:  # object arrays need pickle
            raise DatasetError(f"{path}: an array is stored as Python objects ({err}); "
                               "store 'label' as a unicode string array (dtype '<U…')") from err
    validate(arrays["X"], arrays["action"], arrays["label"], arrays.get("action_params"), source=str(path))
    rest = arrays.get("rest_samples", np.int64(0))
    if rest.shape != () or rest.dtype.kind not in "iu":
        raise DatasetError(f"{path}: field 'rest_samples': expected one integer, got {rest.dtype} {rest.shape}")
    validate_rest_samples(int(rest), arrays["X"].shape[1], source=str(path))
    extras = {k: v for k, v in arrays.items() if k not in ("X", "action", "label", "action_params", "rest_samples")}
    action = arrays["action"]
    action = action.astype(str) if action.dtype.kind in "US" else action.astype(np.int64)
    return PalpationDataset(arrays["X"].astype(float), action, arrays["label"].astype(str),
                            arrays.get("action_params"), extras, int(rest))
