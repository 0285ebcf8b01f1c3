"""A UDP probe across the site link: one-way delay and loss, as a site's own traffic sees them.

The sender stamps each datagram with its sequence number and ``time.monotonic_ns()``; the receiver
subtracts its own clock on arrival. Both sites of a ``SiteNetwork`` share this machine's monotonic
clock (network namespaces do not change it), so the difference is the one-way delay. On two
computers it would need synchronised clocks; this probe is for the one-machine emulation.

``measure(network, ...)`` runs the receiver in one site's namespace and the sender in the other's
(``python -m palpation_ros.sites.probe send|receive``) and returns a ``ProbeResult``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import socket
import struct
import subprocess
import sys
import time

import numpy as np

HEADER = struct.Struct("!IQ")  # sequence number, send time in monotonic ns
DEFAULT_PORT = 47913


@dataclasses.dataclass(frozen=True)
class ProbeResult:
    sent: int
    one_way_ms: np.ndarray  # of the datagrams received, in order of arrival
    sequence: np.ndarray  # their sequence numbers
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
        start = time.monotonic()
        for sequence in range(count):
            wait = start + sequence / rate_hz - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            sock.sendto(HEADER.pack(sequence, time.monotonic_ns()) + padding, (address, port))


def receive(port: int, count: int, idle_timeout_s: float) -> list[tuple[int, int]]:
    """(sequence, one-way ns) of each datagram until ``count`` arrived or none came for ``idle_timeout_s``.

    Prints ``ready`` on stdout once bound, so a sender can start."""
    arrivals = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        sock.bind(("0.0.0.0", port))
        sock.settimeout(idle_timeout_s)
        print("ready", flush=True)
        while len(arrivals) < count:
            try:
                data = sock.recv(65536)
            except TimeoutError:
                break
            now_ns = time.monotonic_ns()
            sequence, sent_ns = HEADER.unpack_from(data)
            arrivals.append((sequence, now_ns - sent_ns))
    return arrivals


def measure(network, sender: str, receiver: str, count: int, rate_hz: float, payload_bytes: int = 64,
            port: int = DEFAULT_PORT, idle_timeout_s: float = 2.0) -> ProbeResult:
    """Probe ``network`` (a ``SiteNetwork`` that is up) from site ``sender`` to site ``receiver``.

    ``idle_timeout_s`` must exceed the link's one-way delay: the receiver stops after that long
    without a datagram (after the last one, or if none arrive, as during an outage)."""
    module = [sys.executable, "-m", "palpation_ros.sites.probe"]
    listener = subprocess.Popen([*network.exec_prefix(receiver), *module, "receive", "--port", str(port),
                                 "--count", str(count), "--idle-timeout", str(idle_timeout_s)],
                                stdout=subprocess.PIPE, text=True)
    try:
        if listener.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the probe receiver at site {receiver} did not start (status {listener.wait()})")
        subprocess.run([*network.exec_prefix(sender), *module, "send", "--to", network.address(receiver),
                        "--port", str(port), "--count", str(count), "--rate", str(rate_hz),
                        "--payload", str(payload_bytes)], check=True)
        arrivals = json.loads(listener.stdout.read() or "[]")
        if listener.wait() != 0:
            raise RuntimeError(f"the probe receiver at site {receiver} failed (status {listener.returncode})")
    finally:
        if listener.poll() is None:
            listener.kill()
            listener.wait()
    arrivals = np.array(arrivals, dtype=np.int64).reshape(-1, 2)
    return ProbeResult(sent=count, one_way_ms=arrivals[:, 1] / 1e6, sequence=arrivals[:, 0], payload_bytes=payload_bytes)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m palpation_ros.sites.probe", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    sender = commands.add_parser("send")
    sender.add_argument("--to", required=True, help="the receiving site's address")
    receiver = commands.add_parser("receive")
    receiver.add_argument("--idle-timeout", type=float, default=2.0, help="seconds without a datagram to stop")
    for sub in (sender, receiver):
        sub.add_argument("--port", type=int, default=DEFAULT_PORT)
        sub.add_argument("--count", type=int, required=True)
    sender.add_argument("--rate", type=float, required=True, help="datagrams per second")
    sender.add_argument("--payload", type=int, default=64, help="UDP payload bytes")
    args = parser.parse_args(argv)
    if args.command == "send":
        send(args.to, args.port, args.count, args.rate, args.payload)
    else:
        print(json.dumps(receive(args.port, args.count, args.idle_timeout)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
