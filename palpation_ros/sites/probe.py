"""A UDP probe across the site link: one-way delay and loss, as a site's own traffic sees them.

The sender stamps each datagram with its sequence number and ``time.time_ns()``; the receiver takes
the kernel's receive stamp of the datagram (``SO_TIMESTAMPNS``: when the frame entered the site's
stack, so a receiver process that the scheduler wakes late does not count as link delay). Both
sites of a ``SiteNetwork`` share this machine's clock (network namespaces do not change it), so
the difference is the one-way delay. On two computers it would need synchronised clocks; this
probe is for the one-machine emulation. Sender and receiver run real-time where allowed (see
``main``), so the figures are the link's, not a busy scheduler's.

``measure(network, ...)`` runs the receiver in one site's namespace and the sender in the other's
(``python -m palpation_ros.sites.probe send|receive``) and returns a ``ProbeResult``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import select
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from typing import TextIO

import numpy as np

from palpation_ros.sites.link import REALTIME_PRIORITY

HEADER = struct.Struct("!IQ")  # sequence number, send time in ns since the epoch
TIMESPEC = struct.Struct("qq")
SO_TIMESTAMPNS = 35  # Linux, asm-generic (x86-64, arm64); the socket module does not name it
SO_RCVBUFFORCE = 33  # as SO_RCVBUF, past net.core.rmem_max (needs CAP_NET_ADMIN, as the namespaces do)
RECEIVE_BUFFER_BYTES = 8 << 20
DEFAULT_PORT = 47913


@dataclasses.dataclass(frozen=True)
class ProbeResult:
    sent: int
    one_way_ms: np.ndarray  # of the datagrams received, in order of arrival
    sequence: np.ndarray  # their sequence numbers
    sent_s: np.ndarray  # their send times, s since the epoch
    arrival_s: np.ndarray  # their arrival times, s since the epoch
    payload_bytes: int  # UDP payload of each datagram

    @property
    def received(self) -> int:
        return len(self.one_way_ms)

    @property
    def loss(self) -> float:
        """Fraction of the sent datagrams that never arrived."""
        return 1.0 - len(np.unique(self.sequence)) / self.sent

    def percentile_ms(self, q: float) -> float:
        return float(np.percentile(self.one_way_ms, q)) if self.received else float("nan")


def send(address: str, port: int, count: int, rate_hz: float, payload_bytes: int) -> None:
    """Send ``count`` datagrams of ``payload_bytes`` to ``address:port``, paced at ``rate_hz``."""
    if payload_bytes < HEADER.size:
        raise ValueError(f"probe payload must be >= {HEADER.size} bytes, got {payload_bytes}")
    padding = bytes(payload_bytes - HEADER.size)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        print("sending", flush=True)
        start = time.monotonic()
        for sequence in range(count):
            wait = start + sequence / rate_hz - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            sock.sendto(HEADER.pack(sequence, time.time_ns()) + padding, (address, port))


def receive(port: int, count: int, stop: TextIO) -> list[tuple[int, int, int]]:
    """(sequence, send ns, arrival ns) of each datagram, until ``count`` arrived or ``stop`` closes.

    Prints ``ready`` on stdout once bound, so a sender can start."""
    arrivals = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, RECEIVE_BUFFER_BYTES)
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        sock.bind(("0.0.0.0", port))
        print("ready", flush=True)
        while len(arrivals) < count:
            if stop in select.select([sock, stop], [], [])[0]:
                break
            data, ancillary, _, _ = sock.recvmsg(65536, socket.CMSG_SPACE(TIMESPEC.size))
            seconds, nanoseconds = next(TIMESPEC.unpack_from(payload) for level, kind, payload in ancillary
                                        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS)
            sequence, sent_ns = HEADER.unpack_from(data)
            arrivals.append((sequence, sent_ns, seconds * 1_000_000_000 + nanoseconds))
    return arrivals


def measure(network, sender: str, receiver: str, count: int, rate_hz: float, payload_bytes: int = 64,
            port: int = DEFAULT_PORT, drain_s: float = 1.0, while_sending: Callable[[], None] | None = None
            ) -> ProbeResult:
    """Probe ``network`` (a ``SiteNetwork`` that is up) from site ``sender`` to site ``receiver``.

    ``while_sending`` is called once the sender has started (e.g. to change the link mid-probe).

    After the last datagram is sent, the receiver waits up to ``drain_s`` for those still on the
    link (so it must exceed the link's one-way delay and queueing) unless all have arrived."""
    module = [sys.executable, "-m", "palpation_ros.sites.probe"]
    listener = subprocess.Popen([*network.exec_prefix(receiver), *module, "receive", "--port", str(port),
                                 "--count", str(count)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        if listener.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the probe receiver at site {receiver} did not start (status {listener.wait()})")
        with subprocess.Popen([*network.exec_prefix(sender), *module, "send", "--to", network.address(receiver),
                               "--port", str(port), "--count", str(count), "--rate", str(rate_hz),
                               "--payload", str(payload_bytes)], stdout=subprocess.PIPE, text=True) as talker:
            if talker.stdout.readline().strip() == "sending" and while_sending is not None:
                while_sending()
            if talker.wait() != 0:
                raise RuntimeError(f"the probe sender at site {sender} failed (status {talker.returncode})")
        try:
            listener.wait(drain_s)
        except subprocess.TimeoutExpired:
            listener.stdin.close()  # the receiver's stop signal
        arrivals = json.loads(listener.stdout.read() or "[]")
        if listener.wait() != 0:
            raise RuntimeError(f"the probe receiver at site {receiver} failed (status {listener.returncode})")
    finally:
        if listener.poll() is None:
            listener.kill()
            listener.wait()
    arrivals = np.array(arrivals, dtype=np.int64).reshape(-1, 3)
    return ProbeResult(sent=count, one_way_ms=(arrivals[:, 2] - arrivals[:, 1]) / 1e6, sequence=arrivals[:, 0],
                       sent_s=arrivals[:, 1] / 1e9, arrival_s=arrivals[:, 2] / 1e9, payload_bytes=payload_bytes)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m palpation_ros.sites.probe", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    sender = commands.add_parser("send")
    sender.add_argument("--to", required=True, help="the receiving site's address")
    receiver = commands.add_parser("receive")
    for sub in (sender, receiver):
        sub.add_argument("--port", type=int, default=DEFAULT_PORT)
        sub.add_argument("--count", type=int, required=True)
    sender.add_argument("--rate", type=float, required=True, help="datagrams per second")
    sender.add_argument("--payload", type=int, default=64, help="UDP payload bytes")
    args = parser.parse_args(argv)
    # The probe measures the link, not this machine's scheduler: it runs real-time where it may,
    # just below the emulator (so it never delays it), or a busy machine would add its own
    # wake-up delays to the figures (a sender preempted between its stamp and its send).
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY - 1))
    except OSError:
        pass
    if args.command == "send":
        send(args.to, args.port, args.count, args.rate, args.payload)
    else:
        print(json.dumps(receive(args.port, args.count, stop=sys.stdin)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
