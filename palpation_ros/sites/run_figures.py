"""What a teleoperation over the link did, from the robot site's bag alone.

The robot's recorder holds both sides' streams: the follower's as produced, the console's (the
leader's states and poses, the hand's and the wall's wrenches, the console's /diagnostics) as they
arrived over the link, each with its header stamp (the sender's clock) and its log time (the
recorder's). So:

- **one-way delay** of the leader's states as the follower received them: its own latency
  histogram in its /diagnostics, receive time − (stamp − the console clock's offset), the offset
  being what its site's pings measure (``site_link``; 0 within a few µs when both sites share a
  host; ``clock_offset_s`` finds the same from the bag). Not the recorder's log times: on a busy
  host the recorder, which yields to the control loops, takes messages late;
- **tracking**: the follower's pad against the leader's, the leader's shifted by that delay
  (``aligned``: what the follower could have matched) and unshifted (``raw``);
- **drops** of the leader's states at the follower: what the follower says it received against what
  the leader says it published, both from their /diagnostics counts (which cross the link reliably);
  and, per console stream, what reached the bag against what its sender published;
- the contact force, the wall's engagement while in contact, and whether the leader oscillates;
- **outages**: when the leader's stream stopped arriving, how far the follower moved meanwhile,
  and how fast it moved right after (against the leader).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from palpation_ros.bags.reader import BagReader
from palpation_ros.graph.diagnostics import status_values
from palpation_ros.graph.latency import histogram_percentile_ms, parse_histogram

CONTACT_N = 1.0  # the follower touches the phantom above this contact force
GAP_S = 0.2  # a pause of the leader's stream this long is an outage
RESUME_WINDOW_S = 0.1
HOLD_AFTER_S = 0.06  # the follower holds once the leader's last state is leader_timeout_s (50 ms) old, + a tick


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


@dataclass
class Stream:
    stamp_s: np.ndarray  # header stamps (the sender's clock)
    received_s: np.ndarray  # log times (the recorder's clock)
    values: np.ndarray  # (N, k)

    @property
    def count(self) -> int:
        return len(self.stamp_s)


@dataclass
class RunFigures:
    one_way_ms: dict  # p50, p99 of the leader's states, offset-corrected; NaN if the offset is unknown
    clock_offset_ms: float | None  # the console's clock ahead of the robot's, from the pings
    tracking_rms_mm: dict  # aligned, raw
    max_contact_force_n: float
    contact_share: float  # of the follower's states
    wall_engaged_share: float  # of the follower's contact states, the wall's feedback was non-zero nearby
    leader_tremor_mm: tuple[float, float]  # RMS of the leader's pad above 5 Hz, first and last third
    rates_hz: dict  # topic -> received rate over the run
    drops: dict  # topic -> 1 − received / published (from the sender's diagnostics)
    outages: list = field(default_factory=list)  # OutageFigures

    def as_dict(self) -> dict:
        out = dict(vars(self))
        out["outages"] = [vars(o) for o in self.outages]
        return out


@dataclass
class OutageFigures:
    start_s: float  # stamp (the console's clock) of the last leader pose before the gap
    duration_s: float
    follower_drift_mm: float  # how far the pad moved while it held (from HOLD_AFTER_S into the gap until it ended)
    resume_follower_speed_mm_s: float  # over the first RESUME_WINDOW_S after the stream returned
    resume_leader_speed_mm_s: float


def read_streams(bag: str | Path) -> dict[str, Stream]:
    """The streams the figures need, decoded once."""
    wanted = {"/leader/ee_pose": "pose", "/follower/ee_pose": "pose", "/leader/joint_states": "none",
              "/follower/contact_wrench": "force", "/leader/feedback_wrench": "force",
              "/link/robot/ping": "none", "/link/console/pong": "pong", "/leader/operator_wrench": "none",
              "/tactile/forces": "none"}
    rows: dict[str, tuple[list, list, list]] = {t: ([], [], []) for t in wanted}
    diagnostics: list = []
    for m in BagReader(bag).messages(list(wanted) + ["/diagnostics"], decode=True):
        msg = m.decoded
        if m.topic == "/diagnostics":
            diagnostics.append(msg)
            continue
        kind = wanted[m.topic]
        stamps, received, values = rows[m.topic]
        stamps.append(_stamp(msg) if hasattr(msg, "header") else m.publish_time_ns * 1e-9)
        received.append(m.log_time_ns * 1e-9)
        if kind == "pose":
            p = msg.pose.position
            values.append((p.x, p.y, p.z))
        elif kind == "force":
            f = msg.wrench.force
            values.append((f.x, f.y, f.z))
        elif kind == "pong":
            values.append((msg.time_ref.sec + 1e-9 * msg.time_ref.nanosec,))
        else:
            values.append(())
    streams = {t: Stream(np.array(s), np.array(r), np.array(v, dtype=float)) for t, (s, r, v) in rows.items()}
    streams["/diagnostics"] = diagnostics  # type: ignore[assignment]
    return streams


def clock_offset_s(streams: dict[str, Stream]) -> float | None:
    """The console's clock ahead of the robot's (s), from the robot's pings answered by the console
    (NTP's estimate from the fastest exchange); None without answered pings."""
    pongs = streams["/link/console/pong"]
    if pongs.count == 0:
        return None
    sent = pongs.values[:, 0]  # the robot ping's stamp (robot clock)
    answered = pongs.stamp_s  # console clock
    received = pongs.received_s  # robot recorder's clock
    fastest = int(np.argmin(received - sent))
    return float(answered[fastest] - 0.5 * (sent[fastest] + received[fastest]))


def _reports(diagnostics, node: str, key: str) -> list[tuple[float, str]]:
    """(stamp s, value) of every ``key`` that ``node`` reported in /diagnostics."""
    return [(_stamp(array), values[key]) for array in diagnostics for status in array.status
            if status.name == node and key in (values := status_values(status))]


def _published_counts(diagnostics, node: str, topic: str) -> list[tuple[float, int]]:
    return [(t, int(v)) for t, v in _reports(diagnostics, node, f"published {topic}")]


def follower_latency_ms(streams, after_s: float) -> dict:
    """p50 and p99 (ms) of the leader's states' latency at the follower, from the histograms it
    reported after ``after_s`` (their difference: the messages in between). The follower took the
    console's clock offset off each stamp itself (its ``clock_offset_from``)."""
    reports = [(t, parse_histogram(v)) for t, v in _reports(streams["/diagnostics"], "follower_arm",
                                                             "leader_joint_states latency_histogram")]
    reports = [r for r in reports if r[0] >= after_s] or reports
    if len(reports) < 2:
        return {"p50": float("nan"), "p99": float("nan")}
    counts = reports[-1][1] - reports[0][1]
    return {q: histogram_percentile_ms(counts, p) for q, p in (("p50", 50), ("p99", 99))}


def follower_drop_rate(streams, after_s: float, delay_s: float = 0.0, offset_s: float = 0.0) -> float:
    """1 − (leader states the follower received) / (states the leader published), after ``after_s``.

    The follower's count at robot time t holds what the leader had published by console time
    t + ``offset_s`` − ``delay_s`` (the one-way delay). Only the follower's reports that fall, so
    shifted, between the leader's first and last report are compared: outside them the leader's
    count is not known (clamped at the leader's last report, which the console sends up to a second
    before it stops, it counted the states sent after it as received but never sent)."""
    published = _published_counts(streams["/diagnostics"], "leader_arm", "/leader/joint_states")
    if len(published) < 2:
        return float("nan")
    times, counts = zip(*published)
    received = [(t + offset_s - delay_s, int(v))
                for t, v in _reports(streams["/diagnostics"], "follower_arm", "leader_joint_states received")]
    received = [(t, v) for t, v in received if t >= after_s and times[0] <= t <= times[-1]]
    if len(received) < 2:
        return float("nan")
    (t0, r0), (t1, r1) = received[0], received[-1]
    sent = np.interp(t1, times, counts) - np.interp(t0, times, counts)
    return float(1.0 - (r1 - r0) / sent) if sent > 0 else float("nan")


def drop_rate(streams: dict[str, Stream], node: str, topic: str) -> float:
    """1 − received / published between the sender's first and last report of ``topic`` (NaN if it
    reported fewer than twice)."""
    counts = _published_counts(streams["/diagnostics"], node, topic)
    if len(counts) < 2 or counts[-1][1] == counts[0][1]:
        return float("nan")
    (t0, n0), (t1, n1) = counts[0], counts[-1]
    stamps = streams[topic].stamp_s
    received = int(((stamps > t0) & (stamps <= t1)).sum())
    return float(1.0 - received / (n1 - n0))


def _tremor_mm(stream: Stream) -> tuple[float, float]:
    """RMS (mm) of the leader's pad position minus its 0.2 s moving mean (what moves faster than
    about 5 Hz), in the first and the last third of the run: a growing oscillation grows it."""
    if stream.count < 30:
        return float("nan"), float("nan")
    rate = (stream.count - 1) / max(stream.stamp_s[-1] - stream.stamp_s[0], 1e-9)
    width = max(3, int(0.2 * rate))
    kernel = np.ones(width) / width
    fast = np.stack([stream.values[:, k] - np.convolve(stream.values[:, k], kernel, mode="same")
                     for k in range(3)], axis=1)[width:-width]
    thirds = np.array_split(np.linalg.norm(fast, axis=1), 3)
    return tuple(float(1e3 * np.sqrt(np.mean(part ** 2))) for part in (thirds[0], thirds[-1]))


def _interpolate(stream: Stream, times_s: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(times_s, stream.stamp_s, stream.values[:, k]) for k in range(3)], axis=1)


def _outages(leader: Stream, follower: Stream, offset_s: float) -> list[OutageFigures]:
    """The gaps in the leader's poses that reached the robot, by their stamps (a pose the link lost
    leaves one; the recorder taking late does not), with what the follower did meanwhile and after.
    Times on the console's clock (the follower's stamps + ``offset_s``)."""
    out = []
    order = np.argsort(leader.stamp_s)
    leader = Stream(leader.stamp_s[order], leader.received_s[order], leader.values[order])
    follower_s = follower.stamp_s + offset_s
    gaps = np.flatnonzero(np.diff(leader.stamp_s) > GAP_S)
    for g in gaps:
        start, end = leader.stamp_s[g], leader.stamp_s[g + 1]
        during = (follower_s >= start + HOLD_AFTER_S) & (follower_s <= end)
        after = (follower_s >= end) & (follower_s <= end + RESUME_WINDOW_S)
        if during.sum() < 2 or after.sum() < 2:
            continue
        held = follower.values[during]
        drift = float(1e3 * np.linalg.norm(held - held[0], axis=1).max())

        def speed(positions, times):
            return float(1e3 * np.linalg.norm(positions[-1] - positions[0]) / max(times[-1] - times[0], 1e-9))

        leader_after = (leader.stamp_s >= end) & (leader.stamp_s <= end + RESUME_WINDOW_S)
        out.append(OutageFigures(
            start_s=float(start), duration_s=float(end - start), follower_drift_mm=drift,
            resume_follower_speed_mm_s=speed(follower.values[after], follower_s[after]),
            resume_leader_speed_mm_s=speed(leader.values[leader_after], leader.stamp_s[leader_after])
            if leader_after.sum() >= 2 else float("nan")))
    return out


def run_figures(bag: str | Path, skip_s: float = 4.0, offset_s: float | None = None) -> RunFigures:
    """The figures of a teleop run recorded at the robot site. The first ``skip_s`` of the leader's
    stream are left out of the tracking and the delay: the follower converging on the leader from its
    own start pose, and the first stalls of processes still starting (bench graph's warm-up, 4 s).
    ``offset_s``: the console's clock ahead of the robot's where it is known otherwise (0 under PTP);
    by default the pings in the bag give it (``clock_offset_s``)."""
    streams = read_streams(bag)
    leader, follower = streams["/leader/ee_pose"], streams["/follower/ee_pose"]
    if leader.count < 10 or follower.count < 10:
        raise ValueError(f"{bag}: too few leader ({leader.count}) or follower ({follower.count}) poses for figures")
    offset = clock_offset_s(streams) if offset_s is None else offset_s
    steady_s = leader.stamp_s[0] + skip_s
    if offset is None:
        one_way = {"p50": float("nan"), "p99": float("nan")}
        delay_s = 0.0
    else:
        one_way = follower_latency_ms(streams, steady_s)
        delay_s = 1e-3 * one_way["p50"] if np.isfinite(one_way["p50"]) else 0.0
    # Follower poses in the console's clock (its stamps are the robot's): t_console = t_robot + offset.
    t_follower = follower.stamp_s + (offset or 0.0)
    window = (t_follower > leader.stamp_s[0] + skip_s + delay_s) & (t_follower < leader.stamp_s[-1])
    errors = {}
    for name, shift in (("aligned", delay_s), ("raw", 0.0)):
        target = _interpolate(leader, t_follower[window] - shift)
        errors[name] = float(1e3 * np.sqrt(np.mean(np.sum((follower.values[window] - target) ** 2, axis=1))))
    contact = streams["/follower/contact_wrench"]
    force = np.linalg.norm(contact.values, axis=1) if contact.count else np.zeros(0)
    touching = force > CONTACT_N
    feedback = streams["/leader/feedback_wrench"]
    engaged = float("nan")
    if touching.any() and feedback.count:
        # Nearest wall answer (by its arrival here) to each contact sample.
        index = np.clip(np.searchsorted(feedback.received_s, contact.received_s[touching]), 0, feedback.count - 1)
        engaged = float((np.linalg.norm(feedback.values[index], axis=1) > 1e-6).mean())
    span = lambda s: max(s.received_s[-1] - s.received_s[0], 1e-9) if s.count > 1 else float("nan")  # noqa: E731
    rates = {t: (s.count - 1) / span(s) if s.count > 1 else 0.0 for t, s in streams.items()
             if isinstance(s, Stream) and not t.startswith("/link/")}
    drops = {"follower /leader/joint_states": follower_drop_rate(streams, steady_s, delay_s, offset or 0.0),
             "/leader/joint_states": drop_rate(streams, "leader_arm", "/leader/joint_states"),
             "/leader/ee_pose": drop_rate(streams, "leader_arm", "/leader/ee_pose"),
             "/leader/operator_wrench": drop_rate(streams, "demonstrator", "/leader/operator_wrench"),
             "/leader/feedback_wrench": drop_rate(streams, "wall_model", "/leader/feedback_wrench")}
    return RunFigures(
        one_way_ms=one_way, clock_offset_ms=None if offset is None else 1e3 * offset, tracking_rms_mm=errors,
        max_contact_force_n=float(force.max()) if force.size else 0.0,
        contact_share=float(touching.mean()) if force.size else 0.0, wall_engaged_share=engaged,
        leader_tremor_mm=_tremor_mm(leader), rates_hz=rates, drops=drops, outages=_outages(leader, follower, offset or 0.0))
