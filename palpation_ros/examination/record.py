"""A palpation bag as the examination needs it: every tactile reading with the pad pose at that moment.

Any rosbag2 MCAP bag with the follower's tool pose (``geometry_msgs/msg/PoseStamped``, world frame; the
tool frame is the pad, z into the surface) and the tactile readings will do; other topics are ignored.
The readings are ``/tactile/forces`` (sensor_msgs/Image 32FC3, rows × cols × [normal, shear x, shear y]
in N, ``sensors/taxels.py``) or, in bags recorded before it, ``/tactile/taxels``
(std_msgs/msg/Float32MultiArray). Stamped readings carry the stamp of the follower state they were
computed from, so both streams are timed by their header stamps; the old taxel message has no header,
so with it both are timed by their log time (the recorder logs both on receipt).
The pad pose at a reading is the pose stream there: position interpolated linearly, rotation taken
from the nearest pose (at the pose stream's 125 Hz the pad turns by about a milliradian between two poses).
The pad velocity, which tells steady pressing from a pad sinking or catching up, is the pose
stream's displacement over ``SPEED_WINDOW_S`` around the reading. Readings outside the pose stream's
time span are dropped, and so are those in a gap of the pose stream, whose pose is unknown
(``timed_readings``). A bag may name its phantom in
metadata.yaml's ``custom_data`` (``phantom``), as ``palpation demos`` writes it.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from palpation_ros.bags.reader import BagReader
from palpation_ros.geometry import matrix_from_quaternion
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sensors.taxels import CHANNELS, find_taxel_topic, has_header, taxel_readings

POSE_TYPE = "geometry_msgs/msg/PoseStamped"
# The pad velocity at a reading is the pose stream's displacement over this window around it: a few
# poses at 125 Hz, so a stall-and-catch-up of the arm shows, while pose jitter averages out.
SPEED_WINDOW_S = 0.05
# A reading in a longer gap of the pose stream has no pose to go with it (at ~1 cm/s the pad moves
# ~1 mm in 0.1 s, what linear interpolation still gets right).
MAX_POSE_GAP_S = 0.1


@dataclasses.dataclass(frozen=True)
class TactileRecord:
    """(N readings) ``readings`` (N, rows, cols, 3) in N, pad pose in the world, ``time_s`` from the first."""

    time_s: np.ndarray
    readings: np.ndarray
    pad_position_m: np.ndarray    # (N, 3)
    pad_rotation: np.ndarray      # (N, 3, 3) pad axes in world
    pad_velocity_m_s: np.ndarray  # (N, 3) world, the pose stream's mean over ±SPEED_WINDOW_S / 2
    truncated: bool = False       # a file of the bag ended early (killed recorder); what was there is read
    phantom: str | None = None    # the phantom the bag names in its custom_data (``palpation demos`` does)
    stalled_readings: int = 0     # dropped: no pose around them, the graph stalled (``timed_readings``)

    @property
    def normal_n(self) -> np.ndarray:
        """(N, taxels) normal force per taxel, taxels in row-major order as ``Pad.taxel_xy``."""
        return self.readings[..., 0].reshape(len(self.readings), -1)

    def pad_in(self, phantom: Phantom) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pad positions (N, 3) m, rotations (N, 3, 3) and velocities (N, 3) m/s in the phantom frame."""
        return (phantom.to_phantom(self.pad_position_m), phantom.rotation.T @ self.pad_rotation,
                self.pad_velocity_m_s @ phantom.rotation)


@dataclasses.dataclass(frozen=True)
class ReplayRun:
    """One replayed path (the lockstep rig's ``sim/replay.py``, or the graph's follower as the examiner
    node saw it): its readings, with the contact force and whether the path pressed at each."""

    state: str                 # the replay's final state: done or aborted
    reason: str
    max_force_n: float         # the largest contact force of the run (N)
    record: TactileRecord      # every skin reading with the pad's pose and velocity (world)
    force_n: np.ndarray        # contact force magnitude at each reading (N)
    pressing: np.ndarray       # at each reading: did the path press into the surface there


def load_record(bag: str | Path, pose_topic: str, taxel_topic: str, rows: int, cols: int,
                progress: bool = False) -> TactileRecord:
    """Read a bag's tactile readings and pad poses; ValueError naming the missing topics or bad data.
    ``taxel_topic`` falls back to the bag's other taxel forms (``sensors/taxels.find_taxel_topic``)."""
    reader = BagReader(bag)
    topics = reader.topics()
    if pose_topic not in topics:
        raise ValueError(f"bag {bag} lacks {pose_topic} ({POSE_TYPE}); it has "
                         f"{', '.join(sorted(topics)) or 'no topics'}")
    if topics[pose_topic].type != POSE_TYPE:
        raise ValueError(f"bag {bag}: {pose_topic} is {topics[pose_topic].type}, not {POSE_TYPE}")
    try:
        taxel_topic_name = find_taxel_topic(topics, taxel_topic)
    except ValueError as err:
        raise ValueError(f"bag {bag} {err}") from None
    wanted = (pose_topic, taxel_topic_name)
    bar = None
    if progress:
        from tqdm import tqdm

        total = sum(count for scan in reader.scans for cid, count in scan.counts.items()
                    if scan.channels[cid].topic in wanted)
        bar = tqdm(total=total, unit="msg", desc=f"reading {Path(bag).name}")
    pose_ns, positions, quaternions, taxel_ns, readings = [], [], [], [], []
    stamped = None  # header stamps when the taxel messages have them, else log times for both streams
    try:  # the bar closes before a corrupt chunk's error is shown
        for message in reader.messages(topics=wanted, decode=True):
            msg = message.decoded
            if message.topic == pose_topic:
                p, o = msg.pose.position, msg.pose.orientation
                pose_ns.append((message.log_time_ns, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec))
                positions.append((p.x, p.y, p.z))
                quaternions.append((o.x, o.y, o.z, o.w))
            else:
                stamped = has_header(msg) if stamped is None else stamped
                taxel_ns.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec if stamped
                                else message.log_time_ns)
                readings.append(taxel_readings(msg, rows, cols, taxel_topic_name)[..., :len(CHANNELS)])
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    empty = [name for name, times in ((pose_topic, pose_ns), (taxel_topic_name, taxel_ns)) if len(times) < 2]
    if empty:
        raise ValueError(f"bag {bag}: fewer than 2 messages on {' and '.join(empty)}")
    pose_ns, taxel_ns = np.asarray(pose_ns).reshape(-1, 2)[:, 1 if stamped else 0], np.asarray(taxel_ns)
    order = np.argsort(pose_ns, kind="stable")  # interpolation needs increasing times
    pose_ns, positions, quaternions = pose_ns[order], np.asarray(positions)[order], np.asarray(quaternions)[order]
    readings = np.asarray(readings)
    if not (np.isfinite(positions).all() and np.isfinite(quaternions).all() and np.isfinite(readings).all()):
        raise ValueError(f"bag {bag}: NaN/Inf in {pose_topic} or {taxel_topic_name}")
    inside = (taxel_ns >= pose_ns[0]) & (taxel_ns <= pose_ns[-1])
    if not inside.any():
        raise ValueError(f"bag {bag}: no {taxel_topic_name} reading falls within the {pose_topic} stream's time span")
    taxel_ns, readings = taxel_ns[inside], readings[inside]
    timed = timed_readings(pose_ns, taxel_ns)
    stalled = int((~timed).sum())
    if not timed.any():
        raise ValueError(f"bag {bag}: no {taxel_topic} reading has a pose stream around it (the graph stalled throughout)")
    taxel_ns, readings = taxel_ns[timed], readings[timed]
    t, position, rotation, velocity = pad_at_readings(pose_ns, positions, quaternions, taxel_ns, taxel_ns[0])
    custom = (reader.metadata or {}).get("custom_data") or {}
    return TactileRecord(t, readings, position, rotation, velocity, truncated=bool(reader.truncated_files),
                         phantom=custom.get("phantom"), stalled_readings=stalled)


def pad_at_readings(pose_ns: np.ndarray, positions_m: np.ndarray, quaternions_xyzw: np.ndarray,
                    reading_ns: np.ndarray, origin_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The pad at each reading of a pose stream (stamps ns, increasing; positions (P, 3), quaternions
    (P, 4)): (times s from ``origin_ns``, positions (N, 3), rotations (N, 3, 3), velocities (N, 3)), as
    the module docstring says. Each depends only on the poses within ``SPEED_WINDOW_S`` / 2 of its
    reading and the ones around them, so a live buffer of the recent poses gives what the whole
    stream gives (``examination/live.py``)."""
    # Times relative to ``origin_ns``, in float seconds, so the interpolation loses no precision.
    t_pose = (np.asarray(pose_ns) - origin_ns) * 1e-9
    t = (np.asarray(reading_ns) - origin_ns) * 1e-9

    def at(times):
        return np.stack([np.interp(times, t_pose, positions_m[:, k]) for k in range(3)], axis=1)

    position = at(t)
    velocity = (at(t + SPEED_WINDOW_S / 2) - at(t - SPEED_WINDOW_S / 2)) / SPEED_WINDOW_S
    nearest = np.clip(np.searchsorted(t_pose, t), 1, len(t_pose) - 1)
    nearest -= (t - t_pose[nearest - 1]) < (t_pose[nearest] - t)
    rotation = np.array([matrix_from_quaternion(quaternions_xyzw[i]) for i in nearest]).reshape(-1, 3, 3)
    return t, position, rotation, velocity


def timed_readings(pose_ns: np.ndarray, taxel_ns: np.ndarray) -> np.ndarray:
    """(readings,) whether a reading's pose is known: it is not inside a gap of the pose stream (log
    times) longer than ``MAX_POSE_GAP_S``. On a loaded machine the replay graph's pose stream reached
    the recorder with gaps of up to 20 s while the taxels kept coming; interpolated across such a gap,
    1300 readings of one press were put at one pose and printed an 8× "inclusion"."""
    after = np.clip(np.searchsorted(pose_ns, taxel_ns), 1, len(pose_ns) - 1)
    return (pose_ns[after] - pose_ns[after - 1]) * 1e-9 <= MAX_POSE_GAP_S
