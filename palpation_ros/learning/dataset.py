"""The palpation path of a demonstration bag, as seed 000's released preprocessing prepares it.

From any rosbag2 MCAP bag holding the follower's tool pose (geometry_msgs/PoseStamped, world frame)
and the tactile skin (``/tactile/forces``, sensor_msgs/Image 32FC3 rows × cols × [normal, shear_x, shear_y],
stamped with the follower state; or, in older bags, ``/tactile/taxels``, std_msgs/Float32MultiArray):

1. drop ``trim_s`` at each end (the seed dropped 200 samples of 1 kHz);
2. keep the span from the first to the last contact: the mean taxel normal force, averaged over
   ``contact_smoothing_s`` and divided by its maximum over the bag, above ``contact_threshold``
   (0.007, as released; the average keeps the skin's noise, about 0.1 % of a firm press per sample
   in the mean, from passing for contact);
3. move the tool position into the phantom frame (x repetition, y stroke, z contact normal);
4. resample it at ``sample_period_s`` (the seed kept every 50th sample of 1 kHz: 20 Hz) by linear
   interpolation of the pose stamps, so bags recorded at any rate give the same series.

Which phantom: the ``phantom`` argument when given, else the bag's ``custom_data`` entry ``phantom``
(``palpation demos`` writes it), else ``silicone_block``.

Times are the messages' header stamps, sorted, so the order the messages were written in does not
matter. Windows of ``window_in`` samples go in and the same window one sample later comes out
(next-sample targets at every step); demonstrations are split whole into train and test sets.
"""
from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np

from palpation_ros.bags.reader import BagReader
from palpation_ros.config import check_positive, from_params, node_params
from palpation_ros.learning.demonstrations import learning_params
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sensors.taxels import find_taxel_topic, has_header, taxel_readings

POSE_TYPE = "geometry_msgs/msg/PoseStamped"
DEFAULT_PHANTOM = "silicone_block"
TACTILE_CHANNELS = 3  # normal, shear_x, shear_y


@dataclasses.dataclass(frozen=True)
class DatasetConfig:
    """The ``dataset`` section of config/learning.yaml."""

    pose_topic: str = "/follower/ee_pose"
    tactile_topic: str = "/tactile/forces"
    contact_threshold: float = 0.007
    contact_smoothing_s: float = 0.1
    trim_s: float = 0.2
    sample_period_s: float = 0.05
    window_in: int = 50
    window_out: int = 50
    window_stride: int = 10
    test_share: float = 0.33
    split_seed: int = 0

    def __post_init__(self):
        check_positive("DatasetConfig", contact_threshold=self.contact_threshold,
                       sample_period_s=self.sample_period_s, window_in=self.window_in,
                       window_out=self.window_out, window_stride=self.window_stride)
        if self.window_out != self.window_in:
            raise ValueError("DatasetConfig: window_out must equal window_in (the output is the input window "
                             f"one sample later), got {self.window_in} in, {self.window_out} out")
        if not 0 < self.test_share < 1:
            raise ValueError(f"DatasetConfig: test_share must be in (0, 1), got {self.test_share}")
        if self.trim_s < 0:
            raise ValueError(f"DatasetConfig: trim_s must be >= 0, got {self.trim_s}")

    @classmethod
    def from_params(cls, params: dict) -> "DatasetConfig":
        return from_params(cls, params, "dataset parameters")

    @classmethod
    def load(cls, path: str | Path | None = None, **overrides) -> "DatasetConfig":
        params = node_params(learning_params(path), "dataset")
        params.update({k: v for k, v in overrides.items() if v is not None})
        return cls.from_params(params)


@dataclasses.dataclass(frozen=True)
class Demonstration:
    """One demonstration's contact span: ``xyz_m`` (N, 3) in the phantom frame every ``period_s``."""

    name: str
    phantom: str
    period_s: float
    xyz_m: np.ndarray
    start_time_s: float  # bag time of the first sample (the first contact)

    @property
    def duration_s(self) -> float:
        return (len(self.xyz_m) - 1) * self.period_s


def read_demonstration(path: str | Path, config: DatasetConfig | None = None,
                       phantom: str | None = None) -> Demonstration:
    """The contact span of one bag (directory or ``.mcap``) in the phantom frame; see the module doc."""
    config = config or DatasetConfig.load()
    path = Path(path)
    reader = BagReader(path)  # FileNotFoundError / ValueError naming a missing, non-MCAP or corrupt file
    topics = reader.topics()
    if config.pose_topic not in topics:
        raise ValueError(f"{path}: the bag lacks {config.pose_topic} ({POSE_TYPE}); it has "
                         f"{', '.join(sorted(topics)) or 'no topics'}")
    if topics[config.pose_topic].type != POSE_TYPE:
        raise ValueError(f"{path}: topic {config.pose_topic} is {topics[config.pose_topic].type}, expected {POSE_TYPE}")
    try:
        tactile_topic = find_taxel_topic(topics, config.tactile_topic)
    except ValueError as err:
        raise ValueError(f"{path}: the bag {err}") from None
    wanted = (config.pose_topic, tactile_topic)
    if reader.truncated_files:
        where, problem = next(iter(reader.truncated_files.items()))
        raise ValueError(f"{where}: the bag is truncated ({problem}); "
                         "re-record it or repair it before learning from it")
    custom = ((reader.metadata or {}).get("custom_data") or {})
    phantom_name = phantom or custom.get("phantom") or DEFAULT_PHANTOM
    poses, contact = [], []
    for message in reader.messages(topics=wanted, decode=True):  # ValueError naming a corrupt chunk or message
        msg = message.decoded
        if message.topic == config.pose_topic:
            stamp, p = msg.header.stamp, msg.pose.position
            poses.append((stamp.sec + stamp.nanosec * 1e-9, p.x, p.y, p.z))
        else:
            # The old Float32MultiArray has no header: its log time is the sample time.
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 if has_header(msg) else message.log_time_ns * 1e-9
            contact.append((stamp, _mean_normal(msg, f"{path} ({message.topic})")))
    poses, contact = np.array(poses).reshape(-1, 4), np.array(contact).reshape(-1, 2)
    return demonstration_from_samples(path.name if path.is_dir() else path.stem, phantom_name, poses, contact,
                                      config, str(path))


def _mean_normal(taxels, where: str) -> float:
    """Mean of the first channel (the normal force) of a decoded taxel image, or of a Float32MultiArray
    whose last layout dimension is the channel (3 when it has no layout)."""
    if has_header(taxels):
        return float(taxel_readings(taxels, taxels.height, taxels.width, where)[..., 0].mean())
    channels = taxels.layout.dim[-1].size if taxels.layout.dim else TACTILE_CHANNELS
    values = np.asarray(taxels.data, dtype=float)
    if channels < 1 or not len(values) or len(values) % channels:
        raise ValueError(f"{where}: a tactile message has {len(values)} values, not a multiple of its "
                         f"{channels} channels")
    return float(values.reshape(-1, channels)[:, 0].mean())


def demonstration_from_samples(name: str, phantom_name: str, poses: np.ndarray, contact: np.ndarray,
                               config: DatasetConfig, where: str) -> Demonstration:
    """``poses`` (N, 4): time s, world x y z m; ``contact`` (M, 2): time s, mean normal force N."""
    for label, rows, topic in (("pose", poses, config.pose_topic), ("tactile", contact, config.tactile_topic)):
        if len(rows) < 2:
            raise ValueError(f"{where}: too short: {len(rows)} {label} message(s) on {topic}")
    poses = poses[np.argsort(poses[:, 0], kind="stable")]
    contact = contact[np.argsort(contact[:, 0], kind="stable")]
    if not np.all(np.isfinite(poses)) or not np.all(np.isfinite(contact)):
        raise ValueError(f"{where}: NaN or infinite values in the pose or tactile messages")
    t0, t1 = max(poses[0, 0], contact[0, 0]) + config.trim_s, min(poses[-1, 0], contact[-1, 0]) - config.trim_s
    kept = contact[(contact[:, 0] >= t0) & (contact[:, 0] <= t1)]
    if len(kept) < 2:
        raise ValueError(f"{where}: too short: under 2 tactile messages once {config.trim_s} s is trimmed at each end")
    width = max(1, int(round(config.contact_smoothing_s / np.median(np.diff(kept[:, 0])))))
    force = np.convolve(kept[:, 1], np.ones(width) / width, mode="same")
    peak = force.max()
    if peak <= 0:
        raise ValueError(f"{where}: no contact: the tactile normal force never rises above zero")
    touching = kept[force / peak > config.contact_threshold, 0]
    start, end = touching[0], touching[-1]
    n = int(np.floor((end - start) / config.sample_period_s)) + 1
    if n < 2 * config.window_in + 1:
        raise ValueError(f"{where}: the contact span is {end - start:.1f} s, too short for windows of "
                         f"{config.window_in} samples at {config.sample_period_s} s")
    times = start + np.arange(n) * config.sample_period_s
    phantom = Phantom.load(phantom_name)
    local = phantom.to_phantom(poses[:, 1:])
    xyz = np.stack([np.interp(times, poses[:, 0], local[:, k]) for k in range(3)], axis=1)
    return Demonstration(name, phantom.name, config.sample_period_s, xyz, float(start))


def demonstration_bags(directory: str | Path) -> list[Path]:
    """The bags in ``directory``: its bag subdirectories and loose ``.mcap`` files, sorted by name
    (or the directory itself when it is one bag)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"bag directory {directory} does not exist")
    if (directory / "metadata.yaml").is_file():
        return [directory]
    bags = sorted(p for p in directory.iterdir()
                  if (p.is_dir() and ((p / "metadata.yaml").is_file() or any(p.glob("*.mcap"))))
                  or (p.is_file() and p.suffix == ".mcap"))
    if not bags:
        raise FileNotFoundError(f"{directory}: no bags (no subdirectory with metadata.yaml, no .mcap file)")
    return bags


def load_demonstrations(directory: str | Path, config: DatasetConfig | None = None, phantom: str | None = None,
                        progress: bool = False) -> list[Demonstration]:
    bags = demonstration_bags(directory)
    if not progress:
        return [read_demonstration(bag, config, phantom) for bag in bags]
    from tqdm import tqdm
    with tqdm(bags, unit="bag", desc="reading demonstrations") as bar:  # closed before a bad bag's error is shown
        return [read_demonstration(bag, config, phantom) for bag in bar]


def split(demonstrations: list[Demonstration], config: DatasetConfig) -> tuple[list, list]:
    """Whole demonstrations into (train, test), ``test_share`` of them (at least one each) held out,
    chosen with ``split_seed``; each side keeps the input order."""
    n = len(demonstrations)
    if n < 2:
        raise ValueError(f"need at least 2 demonstrations to split into train and test, got {n}")
    n_test = min(n - 1, max(1, int(round(config.test_share * n))))
    test = set(np.random.default_rng(config.split_seed).permutation(n)[:n_test].tolist())
    return ([d for i, d in enumerate(demonstrations) if i not in test],
            [d for i, d in enumerate(demonstrations) if i in test])


def windows(demonstrations: list[Demonstration], config: DatasetConfig
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(inputs, targets, index): every window of ``window_in`` samples starting every
    ``window_stride`` samples (W, window_in, 3), the same window one sample later, and each input
    sample's index from the start of its demonstration (W, window_in)."""
    w = config.window_in
    inputs, targets, indexes = [], [], []
    for demo in demonstrations:
        x = demo.xyz_m
        starts = np.arange(0, len(x) - w, config.window_stride)
        index = starts[:, None] + np.arange(w)[None, :]
        inputs.append(x[index])
        targets.append(x[index + 1])
        indexes.append(index)
    return (np.concatenate(inputs).astype(np.float32), np.concatenate(targets).astype(np.float32),
            np.concatenate(indexes))


def data_hash(demonstrations: list[Demonstration]) -> str:
    """SHA-256 of the demonstrations' names and samples (float32), identifying a training set."""
    digest = hashlib.sha256()
    for demo in demonstrations:
        digest.update(demo.name.encode())
        digest.update(np.ascontiguousarray(demo.xyz_m, dtype=np.float32).tobytes())
    return digest.hexdigest()
