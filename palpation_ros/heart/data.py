"""Heart-motion series: readers (CSV, MCAP bag), the seed's synthetic signal and a realistic generator.

A :class:`HeartSeries` is a uniformly sampled 3D trajectory of a point of interest (POI) on the heart
surface, in mm, with optional auxiliary points (APs) on the same surface. Every reader validates what it
returns, so a model never sees NaN samples, times that go backwards or a series too short to train on;
each error names the file, the row or message and the problem.
"""
from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from palpation_ros.config import FileFormatError

# A sample period may wander this much (relative) from the median before the series counts as
# non-uniform: camera timestamps jitter by a few ms, dropped frames show up as multiples of Δt.
UNIFORM_TOLERANCE = 0.25
POI_COLUMNS = ("t", "x", "y", "z")


@dataclasses.dataclass(frozen=True)
class HeartSeries:
    """A POI trajectory (N × 3, mm) sampled at ``t_s`` (N, s), with APs (N × 3k, mm; k may be 0)."""

    t_s: np.ndarray
    poi_mm: np.ndarray
    aux_mm: np.ndarray
    source: str = ""

    def __post_init__(self):
        validate(self.t_s, self.poi_mm, self.aux_mm, self.source or "series", min_samples=2)

    @property
    def n(self) -> int:
        return len(self.t_s)

    @property
    def n_aux(self) -> int:
        """Number of auxiliary points."""
        return self.aux_mm.shape[1] // 3

    @property
    def dt_s(self) -> float:
        """The sample period (median of the time steps)."""
        return float(np.median(np.diff(self.t_s)))

    def features(self, use_aux: bool) -> np.ndarray:
        """N × C model inputs: POI first (columns 0–2), then the APs when asked for."""
        return np.hstack([self.poi_mm, self.aux_mm]) if use_aux and self.n_aux else self.poi_mm.copy()

    def slice(self, start: int, stop: int) -> "HeartSeries":
        return HeartSeries(self.t_s[start:stop], self.poi_mm[start:stop], self.aux_mm[start:stop], self.source)


def validate(t_s: np.ndarray, poi_mm: np.ndarray, aux_mm: np.ndarray, where: str, min_samples: int = 2) -> None:
    """Raise ValueError naming the first problem: shape, too short, NaN/Inf, or non-monotonic times."""
    t_s, poi_mm, aux_mm = np.asarray(t_s), np.asarray(poi_mm), np.asarray(aux_mm)
    if t_s.ndim != 1 or poi_mm.shape != (len(t_s), 3):
        raise ValueError(f"{where}: expected N times and N × 3 POI positions, got {t_s.shape} and {poi_mm.shape}")
    if aux_mm.ndim != 2 or aux_mm.shape[0] != len(t_s) or aux_mm.shape[1] % 3:
        raise ValueError(f"{where}: auxiliary points must be N × 3k, got {aux_mm.shape}")
    if len(t_s) < min_samples:
        raise ValueError(f"{where}: too short: {len(t_s)} samples, need at least {min_samples}")
    for name, values in (("t", t_s[:, None]), ("POI", poi_mm), ("auxiliary", aux_mm)):
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.flatnonzero(bad.any(axis=1))[0])
            raise ValueError(f"{where}: NaN/Inf {name} value in sample {row} (t = {t_s[row]!r})")
    steps = np.diff(t_s)
    if (steps <= 0).any():
        i = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(f"{where}: times are not strictly increasing: sample {i + 1} has t = {t_s[i + 1]:.6g} s "
                         f"after t = {t_s[i]:.6g} s")
    median = float(np.median(steps))
    off = np.abs(steps - median) > UNIFORM_TOLERANCE * median
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise ValueError(f"{where}: sampling is not uniform: step {i} → {i + 1} is {steps[i] * 1e3:.1f} ms, the "
                         f"median step is {median * 1e3:.1f} ms (a gap or a dropped frame; resample first)")


def require_length(series: HeartSeries, n: int, why: str) -> None:
    if series.n < n:
        raise ValueError(f"{series.source or 'series'}: too short: {series.n} samples, {why} needs at least {n}")


def read_csv(path: str | Path) -> HeartSeries:
    """Read ``t,x,y,z`` (s, mm) and optional ``aux<k>_x,aux<k>_y,aux<k>_z`` columns, k = 1, 2, …"""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"heart-motion data not found: {path}")
    with path.open(newline="", encoding="utf-8-sig") as f:  # -sig: a spreadsheet's byte-order mark is no column
        reader = csv.reader(f, strict=True)
        try:
            header = [h.strip() for h in next(reader)]
            rows = [(reader.line_num, r) for r in reader if r and any(c.strip() for c in r)]  # (line, fields)
        except StopIteration:
            raise FileFormatError(f"{path}: empty file (expected a header t,x,y,z[,aux1_x,...])") from None
        except csv.Error as err:
            raise FileFormatError(f"{path}:{reader.line_num}: cannot parse CSV: {err}") from None
        except UnicodeDecodeError as err:
            raise FileFormatError(f"{path}: not a UTF-8 text file ({err.reason})") from None
    missing = [c for c in POI_COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)} (header: {','.join(header)}; "
                         "expected t,x,y,z then optional aux1_x,aux1_y,aux1_z,...)")
    aux_names: list[str] = []
    k = 1
    while f"aux{k}_x" in header or f"aux{k}_y" in header or f"aux{k}_z" in header:
        names = [f"aux{k}_{a}" for a in "xyz"]
        absent = [n for n in names if n not in header]
        if absent:
            raise ValueError(f"{path}: auxiliary point {k} lacks column(s) {', '.join(absent)}")
        aux_names += names
        k += 1
    unknown = [h for h in header if h not in POI_COLUMNS and h not in aux_names]
    if unknown:
        raise ValueError(f"{path}: unexpected column(s) {', '.join(unknown)} (expected t,x,y,z then "
                         "aux1_x,aux1_y,aux1_z,... numbered from 1 without gaps)")
    columns = [header.index(c) for c in (*POI_COLUMNS, *aux_names)]
    values = np.empty((len(rows), len(columns)))
    for i, (line, row) in enumerate(rows):
        if len(row) != len(header):
            raise FileFormatError(f"{path}:{line}: {len(row)} fields, the header has {len(header)}")
        try:
            values[i] = [float(row[c]) for c in columns]
        except ValueError:
            raise FileFormatError(f"{path}:{line}: not a number in {row}") from None
    if not len(rows):
        raise ValueError(f"{path}: too short: no samples after the header")
    validate(values[:, 0], values[:, 1:4], values[:, 4:], str(path))
    return HeartSeries(values[:, 0], values[:, 1:4], values[:, 4:], str(path))


def read_bag(path: str | Path, topic: str = "/heart/poi", aux_topics: tuple[str, ...] | None = ()) -> HeartSeries:
    """Read geometry_msgs/PointStamped messages (POI on ``topic``, APs on ``aux_topics``) from an MCAP bag.

    Times are the message header stamps; the points are taken to be in mm, as the source publishes them.
    Each AP topic must have one message per POI message with the same stamp. ``aux_topics=None``: the
    ``<topic's namespace>/aux1``, ``aux2``, … the bag holds (what heart_motion_source publishes).
    """
    from palpation_ros.bags.reader import BagReader

    reader = BagReader(path)
    topics = reader.topics()
    if aux_topics is None:
        prefix, aux_topics = topic.rsplit("/", 1)[0] + "/aux", ()
        while f"{prefix}{len(aux_topics) + 1}" in topics:
            aux_topics += (f"{prefix}{len(aux_topics) + 1}",)
    wanted = (topic, *aux_topics)
    for name in wanted:
        if name not in topics:
            raise ValueError(f"{path}: no topic {name} in the bag (topics: {', '.join(sorted(topics)) or 'none'})")
        if topics[name].type != "geometry_msgs/msg/PointStamped":
            raise ValueError(f"{path}: topic {name} is {topics[name].type}, expected geometry_msgs/msg/PointStamped")
    samples: dict[str, list[tuple[float, float, float, float]]] = {name: [] for name in wanted}
    for message in reader.messages(topics=wanted, decode=True):
        msg = message.decoded
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        samples[message.topic].append((stamp, msg.point.x, msg.point.y, msg.point.z))
    poi = np.array(samples[topic], dtype=float).reshape(-1, 4)
    aux = []
    for name in aux_topics:
        a = np.array(samples[name], dtype=float).reshape(-1, 4)
        if a.shape != poi.shape or not np.allclose(a[:, 0], poi[:, 0], atol=1e-6):
            raise ValueError(f"{path}: {name} has {len(a)} messages not stamped like the {len(poi)} on {topic}")
        aux.append(a[:, 1:])
    aux_mm = np.hstack(aux) if aux else np.zeros((len(poi), 0))
    where = f"{path} ({topic})"
    if not len(poi):
        raise ValueError(f"{where}: too short: no messages")
    validate(poi[:, 0], poi[:, 1:], aux_mm, where)
    return HeartSeries(poi[:, 0], poi[:, 1:], aux_mm, where)


def load(path: str | Path, topic: str = "/heart/poi", aux_topics: tuple[str, ...] | None = (),
         duration_s: float = 30.0, rate_hz: float = 25.0) -> HeartSeries:
    """A CSV file, an MCAP file or a bag directory; or ``synthetic:`` / ``realistic[:SEED]`` generators
    (``duration_s`` long at ``rate_hz``; files keep their own times)."""
    text = str(path)
    if text.startswith("synthetic"):
        return synthetic_seed(duration_s, rate_hz)
    if text.startswith("realistic"):
        seed = int(text.split(":", 1)[1]) if ":" in text else 0
        return realistic(duration_s, rate_hz, seed=seed)
    path = Path(path)
    if path.is_dir() or path.suffix == ".mcap":
        return read_bag(path, topic, aux_topics)
    if path.suffix.lower() in (".csv", ".txt"):
        return read_csv(path)
    if not path.exists():
        raise FileNotFoundError(f"heart-motion data not found: {path}")
    raise ValueError(f"{path}: unknown data format (expected .csv, .mcap or a bag directory)")


def synthetic_seed(duration_s: float = 30.0, rate_hz: float = 25.0) -> HeartSeries:
    """The seed's simulated signal (§3.1.1): two 1 mm sinusoids of periods 4 s and 0.875 s, no noise.

    The seed calls the 4 s one heartbeat and the 0.875 s one respiration; physiologically it is the other
    way round, which does not change the signal. It is one-dimensional in the seed; here each axis carries
    the same two components with axis-specific phases, so the POI moves on a 3D curve.
    """
    t = np.arange(int(round(duration_s * rate_hz))) / rate_hz
    phases = np.array([0.0, 0.7, 1.9])
    poi = (np.sin(2 * np.pi * t[:, None] / 4.0 + phases)
           + np.sin(2 * np.pi * t[:, None] / 0.875 + 2 * phases))
    return HeartSeries(t, poi, np.zeros((len(t), 0)), "synthetic (seed §3.1.1)")


def realistic(duration_s: float = 30.0, rate_hz: float = 25.0, seed: int = 0,
              heart_rate_bpm: float | None = None, hrv_bpm: float = 3.0,
              breathing_period_s: float | None = None, breathing_variability: float = 0.1,
              irregular_beat_rate: float = 0.03, noise_mm: float = 0.1, n_aux: int = 3) -> HeartSeries:
    """A heart-surface trajectory with what real recordings have and the seed's sinusoids lack.

    - the beat: a mean rate of ``heart_rate_bpm`` (drawn from 60–90 per seed when None) with
      heart-rate variability, a mean-reverting random walk (± ``hrv_bpm``, time constant 5 s), plus
      respiratory sinus arrhythmia (the rate rises on inspiration); each beat a sum of the first four
      harmonics (a sharp systole, a slower diastole);
    - breathing (seed §3.1.2: the in vivo data has it, the phantom not): a period of
      ``breathing_period_s`` (drawn from 3–6 s per seed when None) whose rate wanders by
      ``breathing_variability`` (relative SD, time constant two breaths), an amplitude 0.7–1.3 times
      the beat's fundamental with a breath-to-breath depth variation of 10 %, a slower exhale (a second
      harmonic), along a direction at least 60° from the beat's main one (the heart is carried by the
      diaphragm and the lungs, it contracts along its own axis);
    - irregular beats: with probability ``irregular_beat_rate`` per beat a premature beat (the phase runs
      30–50 % of a beat ahead within 0.1 s) with a stronger contraction that eases back (0.1 s): the
      tissue moves fast then, but never jumps between two frames;
    - measurement noise: white Gaussian, ``noise_mm`` per axis;
    - APs: nearby points move with the POI (scaled, rotated copies of its cardiac and respiratory
      displacements), each with its own measurement noise.

    Deterministic for a seed.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    dt = 1.0 / rate_hz
    t = np.arange(n) * dt
    heart_rate_bpm = rng.uniform(60.0, 90.0) if heart_rate_bpm is None else heart_rate_bpm
    breathing_period_s = rng.uniform(3.0, 6.0) if breathing_period_s is None else breathing_period_s
    # Breathing first: sinus arrhythmia couples it into the heart rate. Its rate and depth wander
    # (Ornstein-Uhlenbeck, time constant two breaths).
    tau_breath_s = 2.0 * breathing_period_s
    wander, depth = np.zeros(n), np.zeros(n)
    for i in range(1, n):
        wander[i] = wander[i - 1] * (1 - dt / tau_breath_s) + np.sqrt(2 * dt / tau_breath_s) * rng.normal()
        depth[i] = depth[i - 1] * (1 - dt / tau_breath_s) + np.sqrt(2 * dt / tau_breath_s) * rng.normal()
    breath_rate = (1 + breathing_variability * wander) / breathing_period_s
    breath_phase = 2 * np.pi * np.cumsum(breath_rate) * dt + rng.uniform(0, 2 * np.pi)
    # Heart rate: Ornstein-Uhlenbeck around the mean (time constant 5 s), plus sinus arrhythmia.
    tau_s, drift = 5.0, np.zeros(n)
    for i in range(1, n):
        drift[i] = drift[i - 1] - drift[i - 1] * dt / tau_s + hrv_bpm * np.sqrt(2 * dt / tau_s) * rng.normal()
    rate_hz_inst = (heart_rate_bpm + drift + 0.5 * hrv_bpm * np.sin(breath_phase)) / 60.0
    ease_s = 0.1  # a premature beat's phase runs ahead, and its contraction eases back, over this long
    phase, strength = np.zeros(n), np.ones(n)
    ahead_left, ahead_rate, boost = 0.0, 0.0, 1.0
    for i in range(1, n):
        step = 2 * np.pi * rate_hz_inst[i] * dt
        if ahead_left > 0:
            extra = min(ahead_left, ahead_rate * dt)
            step, ahead_left = step + extra, ahead_left - extra
        phase[i] = phase[i - 1] + step
        if math.floor(phase[i] / (2 * np.pi)) > math.floor(phase[i - 1] / (2 * np.pi)):  # a new beat starts
            boost = 1.0
            if rng.random() < irregular_beat_rate:
                ahead_left = 2 * np.pi * rng.uniform(0.3, 0.5)
                ahead_rate = ahead_left / ease_s
                boost = rng.uniform(1.2, 1.5)
        strength[i] = strength[i - 1] + (boost - strength[i - 1]) * min(1.0, dt / ease_s)
    harmonics = np.array([1.0, 0.45, 0.2, 0.08])
    harmonic_phase = rng.uniform(0, 2 * np.pi, (4, 3))
    cardiac_dir = np.array([[0.6, -0.5, 2.0], [0.3, 0.4, 0.9], [0.2, -0.1, 0.4], [0.1, 0.1, 0.2]])  # mm
    cardiac = np.zeros((n, 3))
    for k in range(4):
        cardiac += harmonics[k] * cardiac_dir[k] * np.sin((k + 1) * phase[:, None] + harmonic_phase[k])
    cardiac *= strength[:, None]
    beat_axis = cardiac_dir[0] / np.linalg.norm(cardiac_dir[0])
    while True:  # a breathing direction at least 60° from the beat's main one
        breath_axis = rng.normal(size=3)
        breath_axis /= np.linalg.norm(breath_axis)
        if abs(breath_axis @ beat_axis) <= 0.5:
            break
    breath_mm = rng.uniform(0.7, 1.3) * np.linalg.norm(cardiac_dir[0])
    shape = np.sin(breath_phase) + 0.2 * np.sin(2 * breath_phase + 0.4)
    resp = breath_mm * ((1 + 0.1 * depth) * shape)[:, None] * breath_axis
    poi_true = np.array([5.0, -9.0, 52.0]) + cardiac + resp
    poi = poi_true + rng.normal(0, noise_mm, (n, 3))
    aux = []
    for _ in range(n_aux):
        angle = rng.uniform(-0.3, 0.3)
        c, s = np.cos(angle), np.sin(angle)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        offset = rng.uniform(-8, 8, 3)
        point = offset + poi_true[0] + (cardiac * rng.uniform(0.6, 1.2)) @ rot.T + resp * rng.uniform(0.8, 1.1)
        aux.append(point + rng.normal(0, noise_mm, (n, 3)))
    aux_mm = np.hstack(aux) if aux else np.zeros((n, 0))
    return HeartSeries(t, poi, aux_mm, f"realistic generator (seed {seed})")


def write_csv(series: HeartSeries, path: str | Path) -> None:
    """The CSV layout ``read_csv`` reads (6 decimals, as the shared file)."""
    header = list(POI_COLUMNS) + [f"aux{k}_{a}" for k in range(1, series.n_aux + 1) for a in "xyz"]
    values = np.hstack([series.t_s[:, None], series.poi_mm, series.aux_mm])
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in values:
            w.writerow([f"{row[0]:.4f}"] + [f"{v:.6f}" for v in row[1:]])
