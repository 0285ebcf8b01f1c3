"""A run's time series from its bag, as its standard figures (``figures/plots.py``) show them.

Times are header stamps in seconds from the bag's first state (the arms' own clocks), except the
latency, which the follower measures itself and reports each second on /diagnostics (the cumulative
histogram of its ``leader_joint_states`` input; the difference of two reports is that second's).
Any stream the bag lacks is left empty, so a bag of another scenario still gives what it has.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from palpation_ros.bags.reader import BagReader
from palpation_ros.graph.diagnostics import status_values
from palpation_ros.graph.latency import histogram_percentile_ms, parse_histogram
from palpation_ros.sensors.taxels import IMAGE_TOPIC, find_taxel_topic, taxel_readings

POSES = ("/leader/ee_pose", "/follower/ee_pose")
WRENCHES = ("/follower/contact_wrench", "/leader/feedback_wrench", "/tactile/wrench")
LATENCY_KEY = "leader_joint_states latency_histogram"


def _stamp_s(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


@dataclasses.dataclass
class RunSeries:
    """(N,) times ``*_t`` (s from ``origin_s``) with their values; empty arrays for streams not in the bag."""

    name: str
    origin_s: float
    pose_t: dict[str, np.ndarray]          # topic -> (N,)
    pose_m: dict[str, np.ndarray]          # topic -> (N, 3) pad position, world
    wrench_t: dict[str, np.ndarray]
    force_n: dict[str, np.ndarray]         # topic -> (N, 3) force, the message's frame
    taxel_t: np.ndarray
    taxel_normal_n: np.ndarray             # (N, rows, cols)
    latency_t: np.ndarray                  # (M,) end of each second of diagnostics
    latency_ms: np.ndarray                 # (M, 2) p50, p99 of the follower's leader-state latency
    phantom: str | None

    def tracking_error_m(self) -> tuple[np.ndarray, np.ndarray]:
        """(times, |leader pad − follower pad|) at the follower's poses, the leader interpolated there."""
        (lt, lp), (ft, fp) = ((self.pose_t[t], self.pose_m[t]) for t in POSES)
        if len(lt) < 2 or len(ft) < 1:
            return np.zeros(0), np.zeros(0)
        inside = (ft >= lt[0]) & (ft <= lt[-1])
        leader = np.stack([np.interp(ft[inside], lt, lp[:, k]) for k in range(3)], axis=1)
        return ft[inside], np.linalg.norm(leader - fp[inside], axis=1)


def read_run(bag: str | Path, rows: int = 4, cols: int = 6) -> RunSeries:
    """Every series of the module docstring from a bag; ValueError if it has no pose at all."""
    reader = BagReader(bag)
    topics = reader.topics()
    try:
        taxels = find_taxel_topic(topics, IMAGE_TOPIC)
    except ValueError:
        taxels = None
    wanted = [t for t in (*POSES, *WRENCHES, "/diagnostics") if t in topics] + ([taxels] if taxels else [])
    if not any(t in topics for t in POSES):
        raise ValueError(f"bag {bag} has neither {' nor '.join(POSES)}: nothing to plot; it has "
                         f"{', '.join(sorted(topics)) or 'no topics'}")
    series: dict[str, list] = {t: [] for t in wanted}
    for message in reader.messages(topics=wanted, decode=True):
        msg = message.decoded
        if message.topic in POSES:
            p = msg.pose.position
            series[message.topic].append((_stamp_s(msg.header), p.x, p.y, p.z))
        elif message.topic in WRENCHES:
            f = msg.wrench.force
            series[message.topic].append((_stamp_s(msg.header), f.x, f.y, f.z))
        elif message.topic == taxels:
            # The older Float32MultiArray has no header: its log time stands in.
            t = _stamp_s(msg.header) if hasattr(msg, "header") else message.log_time_ns * 1e-9
            series[taxels].append((t, taxel_readings(msg, rows, cols, taxels)[..., 0]))
        else:
            for status in msg.status:
                values = status_values(status)
                if status.name == "follower_arm" and LATENCY_KEY in values:
                    series["/diagnostics"].append((_stamp_s(msg.header), parse_histogram(values[LATENCY_KEY])))
    starts = [rows_[0][0] for t, rows_ in series.items() if rows_ and t in POSES]
    origin = min(starts) if starts else 0.0

    def table(topic):
        rows_ = np.array(series.get(topic) or np.zeros((0, 4)), dtype=float).reshape(-1, 4)
        rows_ = rows_[np.argsort(rows_[:, 0], kind="stable")]
        return rows_[:, 0] - origin, rows_[:, 1:]

    poses, wrenches = {t: table(t) for t in POSES}, {t: table(t) for t in WRENCHES}
    taxel_rows = sorted(series.get(taxels) or [], key=lambda r: r[0])
    latency = series.get("/diagnostics") or []
    per_second = [(t1 - origin, [histogram_percentile_ms(h1 - h0, p) for p in (50, 99)])
                  for (_, h0), (t1, h1) in zip(latency, latency[1:])]
    return RunSeries(
        name=Path(bag).name, origin_s=origin,
        pose_t={t: v[0] for t, v in poses.items()}, pose_m={t: v[1] for t, v in poses.items()},
        wrench_t={t: v[0] for t, v in wrenches.items()}, force_n={t: v[1] for t, v in wrenches.items()},
        taxel_t=np.array([r[0] - origin for r in taxel_rows]),
        taxel_normal_n=np.array([r[1] for r in taxel_rows]).reshape(-1, rows, cols),
        latency_t=np.array([t for t, _ in per_second]), latency_ms=np.array([v for _, v in per_second]).reshape(-1, 2),
        phantom=((reader.metadata or {}).get("custom_data") or {}).get("phantom"))
