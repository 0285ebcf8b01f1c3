"""The link emulator: a user-space network between the two sites, since this kernel has no netem.

One process, started by ``SiteNetwork`` inside the router namespace, opens two TAP devices, moves
one into each site's namespace, and forwards Ethernet frames between them through a timed queue per
direction. At L2, so ARP and multicast work and both sites share one subnet.

Why TAP devices rather than veth pairs read with AF_PACKET sockets: the kernel hands a TAP's reader
exactly the frames the site sends (a packet socket on a veth also sees its own outgoing frames, and
may see offloaded super-frames larger than the MTU), and a TAP device disappears with the file
descriptor that made it, so a crashed emulator leaves no link behind.

Each direction applies, in this order:

- an outage: while the link is down nothing passes, neither frames arriving nor frames queued;
- random loss from a seeded generator (a lost frame takes no link time);
- a rate limit, as serialisation delay: a frame of B bytes holds the link for ``8 B / rate``;
- one-way delay plus jitter drawn uniformly from ``[-jitter, +jitter]`` (clipped at 0), as netem's
  default; frames leave in order of their due time, so jitter larger than the packet spacing
  reorders them, as netem's do.

While frames keep coming over a link delayed by at least ``PERIOD_NS`` (1 ms), the loop wakes once
a period, reads every frame that arrived in it (its arrival taken as the period's middle) and sends
every frame due before the next period's middle. Woken per frame instead, it cost the teleop graph
a wake-up of this real-time process per frame, each preempting an arm's loop on one of the two
cores: served per period, the emulator took 0.10-0.12 of a core there instead of 0.22 (0.5 ms
periods: 0.15-0.17; docs/sites.md, "The link emulator"), for a delay within ±1 ms of the one asked
and unbiased. An undelayed link is served per frame: a frame cannot leave before it is read, so a
period would add half of one on average. When a period brings no frame the loop sleeps until one
arrives or the next queued frame is due, so an idle link costs nothing and a lone frame keeps its
exact time.

Runtime control is a JSON request per connection on a unix socket (``request``), used by
``SiteNetwork.set`` and ``palpation sites set``.
"""
from __future__ import annotations

import argparse
import dataclasses
import fcntl
import heapq
import json
import os
import random
import select
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

TUNSETIFF = 0x400454CA
IFF_TAP = 0x0002
IFF_NO_PI = 0x1000
MAX_FRAME_BYTES = 65536
# A frame due within this much of now leaves in the same pass rather than after one more wake-up.
EARLY_NS = 20_000
PERIOD_NS = 1_000_000  # how often a busy, delayed link is served (module docstring)
REALTIME_PRIORITY = 10  # of 1..99: above every normal process, below the kernel's own RT threads


@dataclasses.dataclass(frozen=True)
class LinkSettings:
    """What the link does to every frame, each direction alike."""

    delay_ms: float = 0.0  # one-way
    jitter_ms: float = 0.0  # uniform in [-jitter, +jitter] around the delay
    loss: float = 0.0  # fraction of frames dropped at random, 0..1 (0.01 = 1 %)
    rate_mbit: float = 0.0  # link rate in Mbit/s; 0 = unlimited
    limit_packets: int = 10000  # frames queued per direction before tail drop

    def __post_init__(self):
        for name in ("delay_ms", "jitter_ms", "rate_mbit"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"link {name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"link loss is a fraction in [0, 1] (0.01 = 1 %), got {self.loss}")
        if self.limit_packets < 1:
            raise ValueError(f"link limit_packets must be >= 1, got {self.limit_packets}")

    def changed(self, **changes) -> LinkSettings:
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown link settings {sorted(unknown)}; known: "
                             f"{[f.name for f in dataclasses.fields(self)]}")
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})


class Direction:
    """One direction of the link: frames read from one TAP, queued by due time, written to the other."""

    def __init__(self, name: str, out_fd: int, rng: random.Random):
        self.name = name
        self.out_fd = out_fd
        self.rng = rng
        self.queue: list[tuple[int, int, bytes]] = []  # (due ns, arrival order, frame): a heap
        self.arrivals = 0
        self.busy_until_ns = 0  # when the rate-limited link finishes serialising the last frame
        self.counters = dict.fromkeys(("packets", "bytes", "delivered_packets", "delivered_bytes",
                                       "lost_packets", "down_packets", "overflow_packets"), 0)

    def accept(self, frame: bytes, now_ns: int, settings: LinkSettings, link_up: bool) -> None:
        counters = self.counters
        counters["packets"] += 1
        counters["bytes"] += len(frame)
        if not link_up:
            counters["down_packets"] += 1
            return
        if settings.loss and self.rng.random() < settings.loss:
            counters["lost_packets"] += 1
            return
        if len(self.queue) >= settings.limit_packets:
            counters["overflow_packets"] += 1
            return
        sent_ns = now_ns
        if settings.rate_mbit:
            sent_ns = max(now_ns, self.busy_until_ns) + round(len(frame) * 8e3 / settings.rate_mbit)
            self.busy_until_ns = sent_ns
        delay_ms = settings.delay_ms
        if settings.jitter_ms:
            delay_ms = max(0.0, delay_ms + self.rng.uniform(-settings.jitter_ms, settings.jitter_ms))
        self.arrivals += 1
        heapq.heappush(self.queue, (sent_ns + round(delay_ms * 1e6), self.arrivals, frame))

    def deliver_due(self, due_ns: int, link_up: bool) -> None:
        """Send every queued frame due by ``due_ns``."""
        queue, counters = self.queue, self.counters
        while queue and queue[0][0] <= due_ns:
            frame = heapq.heappop(queue)[2]
            if not link_up:
                counters["down_packets"] += 1
                continue
            try:
                os.write(self.out_fd, frame)
            except OSError:  # the site's interface is down or its queue full: the frame is lost
                counters["overflow_packets"] += 1
                continue
            counters["delivered_packets"] += 1
            counters["delivered_bytes"] += len(frame)


def open_tap(name: str) -> int:
    """A new, non-persistent TAP device (it disappears when the returned descriptor closes)."""
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TAP | IFF_NO_PI))
    return fd


class Emulator:
    """The forwarding loop between two TAP devices, with its control socket."""

    def __init__(self, taps: dict[str, int], control_path: Path, settings: LinkSettings, seed: int,
                 owner_pid: int | None):
        (site_a, fd_a), (site_b, fd_b) = taps.items()
        rng = random.Random(seed)
        self.directions = {fd_a: Direction(f"{site_a}_to_{site_b}", fd_b, rng),
                           fd_b: Direction(f"{site_b}_to_{site_a}", fd_a, rng)}
        self.settings = settings
        self.seed = seed
        self.link_up = True
        self.up_at_ns: int | None = None  # the end of a timed outage
        self.outages = 0
        self.running = True
        self.clients: dict[int, tuple[socket.socket, bytearray]] = {}  # control connections being read
        self.control = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        control_path.unlink(missing_ok=True)
        self.control.bind(str(control_path))
        self.control.listen(8)
        # A pidfd turns readable when the owner exits, however it exits (SIGKILL included).
        self.owner_fd = os.pidfd_open(owner_pid) if owner_pid else None

    def run(self) -> None:
        control = [self.control.fileno()] + ([self.owner_fd] if self.owner_fd else [])
        taps = list(self.directions)
        directions = list(self.directions.values())
        busy = False  # frames arrived in the last period of a delayed link: serve the TAPs once a period
        served_ns = next_ns = time.monotonic_ns()
        while self.running:
            if busy:
                wake_ns, listening = next_ns, control
            else:  # wait for a frame, or for the first queued one to fall due
                heads = [d.queue[0][0] for d in directions if d.queue]
                wake_ns, listening = (min(heads) if heads else None), control + taps
            if self.up_at_ns is not None and (wake_ns is None or self.up_at_ns < wake_ns):
                wake_ns = self.up_at_ns
            timeout = None if wake_ns is None else max(0.0, (wake_ns - time.monotonic_ns()) / 1e9)
            ready = select.select(listening + list(self.clients), (), (), timeout)[0]
            now_ns = time.monotonic_ns()
            if self.up_at_ns is not None and now_ns >= self.up_at_ns:
                self.link_up, self.up_at_ns = True, None
            for fd in ready:
                if fd == self.owner_fd:
                    self.running = False
                elif fd == self.control.fileno():
                    connection = self.control.accept()[0]
                    connection.setblocking(False)
                    self.clients[connection.fileno()] = (connection, bytearray())
                elif fd in self.clients:
                    self.serve_client(fd)
            if busy and now_ns < next_ns:
                continue  # a control request within the period
            # A frame that woke this loop arrived now; in a busy period, frames arrived all along it.
            arrival_ns = (served_ns + now_ns) // 2 if busy else now_ns
            frames = sum(self.read_frames(fd, arrival_ns) for fd in taps)
            # Busy: what falls due before the next period's middle leaves now (nearest wake-up).
            due_ns = now_ns + (PERIOD_NS // 2 if busy else EARLY_NS)
            for direction in directions:
                if direction.queue:
                    direction.deliver_due(due_ns, self.link_up)
            busy = frames > 0 and self.settings.delay_ms * 1e6 >= PERIOD_NS
            served_ns, next_ns = now_ns, now_ns + PERIOD_NS

    def read_frames(self, fd: int, arrival_ns: int) -> int:
        """Take every frame waiting on a TAP, as arrived at ``arrival_ns``; returns how many."""
        direction = self.directions[fd]
        count = 0
        while True:
            try:
                frame = os.read(fd, MAX_FRAME_BYTES)
            except BlockingIOError:
                return count
            direction.accept(frame, arrival_ns, self.settings, self.link_up)
            count += 1

    def serve_client(self, fd: int) -> None:
        """Read what a control client sent; once its request line is complete, answer and close.

        Never blocks, so a slow client cannot hold up the frames."""
        connection, received = self.clients[fd]
        try:
            chunk = connection.recv(65536)
        except BlockingIOError:
            return
        except OSError:
            chunk = b""
        received += chunk
        complete = received.endswith(b"\n")
        if chunk and not complete:
            return
        del self.clients[fd]
        with connection:
            if not complete:
                return  # the client went away before its request was complete
            try:
                reply = self.handle(json.loads(received))
            except (ValueError, TypeError, KeyError) as err:
                reply = {"error": str(err)}
            try:  # a reply is far smaller than a unix socket's buffer, so this send completes at once
                connection.send(json.dumps(reply).encode() + b"\n")
            except OSError:
                pass

    def handle(self, message: dict) -> dict:
        command = message.pop("command")
        if command == "set":
            self.settings = self.settings.changed(**message)
        elif command == "outage":
            seconds = float(message["seconds"])
            if not seconds > 0:
                raise ValueError(f"outage seconds must be > 0, got {seconds}")
            self.link_up, self.up_at_ns = False, time.monotonic_ns() + round(seconds * 1e9)
            self.outages += 1
        elif command == "link":
            self.link_up, self.up_at_ns = bool(message["up"]), None
            self.outages += 0 if self.link_up else 1
        elif command == "stop":
            self.running = False
        elif command != "state":
            raise ValueError(f"unknown link command {command!r}")
        return self.state()

    def state(self) -> dict:
        now_ns = time.monotonic_ns()
        return {"settings": dataclasses.asdict(self.settings), "seed": self.seed, "link_up": self.link_up,
                "outage_left_s": (self.up_at_ns - now_ns) / 1e9 if self.up_at_ns else 0.0,
                "outages": self.outages, "pid": os.getpid(),
                "counters": {d.name: dict(d.counters, queued=len(d.queue)) for d in self.directions.values()}}


def read_line(connection: socket.socket) -> bytes:
    data = b""
    while not data.endswith(b"\n"):
        chunk = connection.recv(65536)
        if not chunk:
            break
        data += chunk
    return data


def request(control_path: Path, command: str, timeout_s: float = 5.0, **fields) -> dict:
    """Send one command to a running emulator and return its state after it; raises on its error."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as connection:
        connection.settimeout(timeout_s)
        connection.connect(str(control_path))
        connection.sendall(json.dumps({"command": command, **fields}).encode() + b"\n")
        reply = json.loads(read_line(connection) or b"{}")
    if "error" in reply:
        raise ValueError(f"link emulator: {reply['error']}")
    return reply


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m palpation_ros.sites.link", description=__doc__.split("\n")[0])
    parser.add_argument("--tap", action="append", required=True, metavar="SITE:DEVICE:NETNS",
                        help="a TAP device to create for a site and move into its namespace; give two")
    parser.add_argument("--control", type=Path, required=True, help="unix socket path for runtime control")
    parser.add_argument("--settings", default="{}", help="initial LinkSettings as JSON")
    parser.add_argument("--seed", type=int, default=0, help="seed of the loss and jitter generator")
    parser.add_argument("--owner-pid", type=int, help="exit and remove --cleanup namespaces when it exits")
    parser.add_argument("--cleanup", action="append", default=[], metavar="NETNS",
                        help="namespaces to delete when the emulator stops")
    args = parser.parse_args(argv)
    taps = [spec.split(":") for spec in args.tap]
    if len(taps) != 2 or any(len(tap) != 3 for tap in taps):
        parser.error(f"give exactly two --tap SITE:DEVICE:NETNS, got {args.tap}")
    # The emulator stands in for a link that netem would run in the kernel's softirqs, above every
    # process, so its timing must not depend on how busy the machine is: it runs real-time
    # (SCHED_FIFO, which also wakes it without timer slack; the kernel's RT throttling still
    # leaves others 5 % of each core). It needs a fraction of a core (docs/sites.md), so this
    # takes little from anyone. Where real-time is refused it undoes at least an inherited nice.
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
    except OSError:
        os.setpriority(os.PRIO_PROCESS, 0, 0)
    fds = {site: open_tap(device) for site, device, _ in taps}
    for _, device, netns in taps:
        subprocess.run(["ip", "link", "set", "dev", device, "netns", netns], check=True)
    emulator = Emulator(fds, args.control, LinkSettings(**json.loads(args.settings)), args.seed, args.owner_pid)
    # Raise out of select (which PEP 475 would otherwise resume) so that the cleanup below runs.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
    try:
        emulator.run()
    finally:
        args.control.unlink(missing_ok=True)
        for fd in fds.values():
            os.close(fd)
        for netns in args.cleanup:
            subprocess.run(["ip", "netns", "delete", netns], stderr=subprocess.DEVNULL, check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
