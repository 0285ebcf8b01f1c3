"""The link between two sites as each end sees it: round trip, clock offset, up or down, outages.

Each site pings the other a few times a second and answers the other's pings. One exchange gives
the local send time t1, the peer's answer time t2 (its clock) and the local receive time t4; with
the answer sent as soon as the ping arrives, the round trip is t4 − t1 and the peer's clock is
ahead of ours by offset = t2 − (t1 + t4) / 2, as NTP computes it. Offset's error is at most half the
round trip's asymmetry, so the estimate is the offset of the fastest exchange among the recent ones
(the one least delayed by queues). Until ``min_exchanges`` exchanges are in, the offset is unknown,
and so is every latency measured from the other site's stamps.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PeerClockConfig:
    window: int = 64  # recent exchanges the offset is chosen from
    min_exchanges: int = 4  # fewer: the offset is unknown
    down_after_s: float = 0.5  # nothing heard from the peer for this long: the link is down


@dataclass(frozen=True)
class Outage:
    start_s: float  # local time of the last message before the silence (s)
    end_s: float | None  # when the peer was heard again (None: still down)

    def duration_s(self, now_s: float) -> float:
        return (now_s if self.end_s is None else self.end_s) - self.start_s


class PeerClock:
    def __init__(self, config: PeerClockConfig = PeerClockConfig()):
        self.config = config
        self.exchanges: deque[tuple[float, float]] = deque(maxlen=config.window)  # (round trip, offset), s
        self.last_heard_s: float | None = None
        self.outages: list[Outage] = []

    def heard(self, now_s: float) -> None:
        """Anything arrived from the peer at local time ``now_s``; ends an outage."""
        if self.outages and self.outages[-1].end_s is None:
            self.outages[-1] = Outage(self.outages[-1].start_s, now_s)
        self.last_heard_s = now_s

    def exchange(self, sent_s: float, peer_s: float, received_s: float) -> None:
        """One answered ping: local send time, the peer's answer stamp, local receive time (s)."""
        if not (np.isfinite([sent_s, peer_s, received_s]).all() and received_s >= sent_s):
            raise ValueError(f"inconsistent ping exchange: sent {sent_s}, answered {peer_s}, received {received_s}")
        self.exchanges.append((received_s - sent_s, peer_s - 0.5 * (sent_s + received_s)))
        self.heard(received_s)

    def update(self, now_s: float) -> None:
        """Opens an outage once the peer has been silent for ``down_after_s``."""
        if self.last_heard_s is None or (self.outages and self.outages[-1].end_s is None):
            return
        if now_s - self.last_heard_s > self.config.down_after_s:
            self.outages.append(Outage(self.last_heard_s, None))

    def is_up(self, now_s: float) -> bool:
        return self.last_heard_s is not None and now_s - self.last_heard_s <= self.config.down_after_s

    @property
    def offset_known(self) -> bool:
        return len(self.exchanges) >= self.config.min_exchanges

    def offset_s(self) -> float | None:
        """How far the peer's clock is ahead of ours (s), from the fastest recent exchange; None if unknown."""
        if not self.offset_known:
            return None
        return min(self.exchanges)[1]

    def round_trip_s(self, percent: float = 50.0) -> float | None:
        if not self.exchanges:
            return None
        return float(np.percentile([rtt for rtt, _ in self.exchanges], percent))

    def peer_to_local_s(self, peer_stamp_s: float) -> float | None:
        """A stamp of the peer's clock on ours; None while the offset is unknown."""
        offset = self.offset_s()
        return None if offset is None else peer_stamp_s - offset
