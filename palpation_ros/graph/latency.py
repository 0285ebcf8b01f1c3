"""Message latency histograms: what a node's InputMonitor keeps and its /diagnostics carry.

A node adds each message's latency (receive time − header stamp) to a cumulative histogram of
``LATENCY_BIN_S`` bins and publishes it as ``bin:count`` pairs; the difference of two samples is the
histogram of the messages in between, so a benchmark gets exact percentiles over its steady window
rather than since start.
"""
from __future__ import annotations

import math
import time

import numpy as np

LATENCY_BIN_S = 2e-5
LATENCY_BINS = 12500  # 0–250 ms in 20 µs bins (a 100 ms link fits); one more bin collects everything above


def histogram_percentile_ms(counts, percent: float) -> float:
    """The latency (ms) below which ``percent`` % of a histogram's messages lie; NaN if it is empty."""
    counts = np.asarray(counts)
    if counts.sum() == 0:
        return math.nan
    index = int(np.searchsorted(np.cumsum(counts), percent / 100.0 * counts.sum()))
    return round(1e3 * (index + 1) * LATENCY_BIN_S, 3)  # upper edge of the bin


def histogram_text(counts) -> str:
    """``bin:count`` pairs of the non-empty bins."""
    return " ".join(f"{i}:{c}" for i, c in enumerate(counts) if c)


def parse_histogram(text: str) -> np.ndarray:
    """The counts of a ``histogram_text``; ValueError on a malformed one."""
    counts = np.zeros(LATENCY_BINS + 1, dtype=np.int64)
    for pair in text.split():
        index, _, count = pair.partition(":")
        if not (index.isdigit() and count.isdigit()) or int(index) > LATENCY_BINS:
            raise ValueError(f"malformed latency histogram entry '{pair}'")
        counts[int(index)] = int(count)
    return counts


def measure_stalls(seconds: float = 5.0, threshold_s: float = 5e-4) -> dict:
    """How much of the wall time this process did not run although it never slept: a busy loop reads
    the clock and counts each gap above ``threshold_s``. On an idle machine the gaps are the
    hypervisor's (a VM's vCPU taken away) or the kernel's, and no scheduling setting of ours removes
    them: they bound what any 1 kHz loop here can achieve. Best run before the graph starts."""
    gaps = []
    start = last = time.monotonic()
    while last - start < seconds:
        now = time.monotonic()
        if now - last > threshold_s:
            gaps.append(now - last)
        last = now
    gaps_ms = 1e3 * np.array(gaps)
    return {"seconds": seconds, "lost_share": float(gaps_ms.sum() / 1e3 / (last - start)),
            "stalls_over_2ms": int((gaps_ms > 2.0).sum()), "stalls_over_10ms": int((gaps_ms > 10.0).sum()),
            "max_ms": float(gaps_ms.max()) if gaps else 0.0}
