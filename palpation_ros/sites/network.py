"""Two hosts on one machine: a network namespace per site, joined through the link emulator.

``SiteNetwork("palpation")`` makes three namespaces:

- ``palpation-console`` and ``palpation-robot``, one per site, each with loopback and one interface
  (``tap-console`` / ``tap-robot``) holding the site's address in a private /24 (10.213.0.1 and
  10.213.0.2 by default) and a multicast route, and IPv6 off (so the link carries only what the
  sites send: no router solicitations or MLD reports);
- ``palpation-link``, the router namespace where the emulator (``palpation_ros.sites.link``) runs
  and forwards frames between the two interfaces.

No interface of these namespaces touches the host's own, so nothing reaches the host or beyond.
A site's processes run under ``exec_prefix(site)`` (``ip netns exec <namespace>``), the same
commands as on a computer of their own.

Clean-up: ``down()``, leaving the ``with`` block and the owner's normal exit remove namespaces and
links. If the owning process dies otherwise (SIGKILL, a crash), the emulator sees it (a pidfd on
the owner) and removes them itself. If both die at once, the next ``up()`` of the same name finds
the stale set from its state file and removes it first. ``detach=True`` (``palpation sites up``)
makes a network that outlives the command and stays until ``palpation sites down``.

Needs root (network namespaces and /dev/net/tun); ``unavailable_reason()`` says what is missing.
"""
from __future__ import annotations

import atexit
import dataclasses
import ipaddress
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from palpation_ros.sites.link import LinkSettings, request

SITES = ("console", "robot")
STATE_DIR = Path("/run/palpation-sites")
DEFAULT_NAME = "palpation"
DEFAULT_SUBNET = "10.213.0.0/24"
START_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 5.0
TAP_QUEUE_FRAMES = 10000
PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # so the emulator imports this very palpation_ros


class SiteNetworkError(RuntimeError):
    """A site network cannot be made, reached or changed; the message says why."""


def unavailable_reason() -> str | None:
    """Why site networks cannot be made here, or None when they can."""
    if os.geteuid() != 0:
        return "site networks need root (network namespaces and TAP devices)"
    if shutil.which("ip") is None:
        return "site networks need the `ip` command (iproute2)"
    if not Path("/dev/net/tun").exists():
        return "site networks need /dev/net/tun (the tun kernel module)"
    probe = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"`ip netns` does not work here: {probe.stderr.strip()}"
    return None


def ip(*args: str) -> str:
    """Run ``ip ARGS``; a failure raises with ip's own message."""
    result = subprocess.run(["ip", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise SiteNetworkError(f"`ip {' '.join(args)}` failed: {result.stderr.strip()}")
    return result.stdout


def netns_exec(namespace: str) -> list[str]:
    return ["ip", "netns", "exec", namespace]


def existing_namespaces() -> set[str]:
    return {line.split()[0] for line in ip("netns", "list").splitlines() if line.strip()}


def process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class SiteNetwork:
    """The console and robot sites, each in its own namespace, and the emulated link between them."""

    def __init__(self, name: str = DEFAULT_NAME, subnet: str = DEFAULT_SUBNET,
                 settings: LinkSettings | None = None, seed: int = 0, detach: bool = False):
        if not name.replace("-", "").isalnum():
            raise ValueError(f"site network name {name!r} must be letters, digits and '-'")
        network = ipaddress.ip_network(subnet)
        if not network.is_private or network.num_addresses < 4:
            raise ValueError(f"site subnet {subnet} must be a private IPv4 network with room for two hosts")
        self.name = name
        self.subnet = network
        hosts = network.hosts()
        self.addresses = {site: str(next(hosts)) for site in SITES}
        self.namespaces = {site: f"{name}-{site}" for site in SITES}
        self.router_namespace = f"{name}-link"
        self.interfaces = {site: f"tap-{site}" for site in SITES}
        self.initial_settings = settings or LinkSettings()
        self.seed = seed
        self.detach = detach
        self.state_file = STATE_DIR / f"{name}.json"
        self.control_path = STATE_DIR / f"{name}.sock"
        self.log_path = STATE_DIR / f"{name}.log"
        self.emulator: subprocess.Popen | None = None
        self.emulator_pid: int | None = None

    # -- the sites ------------------------------------------------------------------------------

    def check_site(self, site: str) -> None:
        if site not in SITES:
            raise ValueError(f"unknown site {site!r}; the sites are {', '.join(SITES)}")

    def address(self, site: str) -> str:
        """The site's IPv4 address, as its peer reaches it over the link."""
        self.check_site(site)
        return self.addresses[site]

    def namespace(self, site: str) -> str:
        self.check_site(site)
        return self.namespaces[site]

    def interface(self, site: str) -> str:
        """The name of the site's one network interface (besides loopback) inside its namespace."""
        self.check_site(site)
        return self.interfaces[site]

    def exec_prefix(self, site: str) -> list[str]:
        """Prepend to a command to run it at the site: ``['ip', 'netns', 'exec', namespace]``."""
        return netns_exec(self.namespace(site))

    # -- up and down ----------------------------------------------------------------------------

    def up(self) -> SiteNetwork:
        """Make the namespaces, start the emulator, give the sites their addresses."""
        reason = unavailable_reason()
        if reason:
            raise SiteNetworkError(reason)
        self.remove_stale()
        STATE_DIR.mkdir(parents=True, exist_ok=True)
        try:
            for namespace in [self.router_namespace, *self.namespaces.values()]:
                ip("netns", "add", namespace)
                ip("-n", namespace, "link", "set", "lo", "up")
            for namespace in self.namespaces.values():
                subprocess.run([*netns_exec(namespace), "sysctl", "-qw",
                                "net.ipv6.conf.all.disable_ipv6=1", "net.ipv6.conf.default.disable_ipv6=1"],
                               check=True, capture_output=True)
            self.start_emulator()
            for site in SITES:
                namespace, device = self.namespaces[site], self.interfaces[site]
                ip("-n", namespace, "addr", "add", f"{self.addresses[site]}/{self.subnet.prefixlen}", "dev", device)
                # A long queue at the TAP, so frames wait rather than drop if the emulator is slow to read.
                ip("-n", namespace, "link", "set", "dev", device, "txqueuelen", str(TAP_QUEUE_FRAMES), "up")
                ip("-n", namespace, "route", "add", "224.0.0.0/4", "dev", device)
            self.write_state()
        except BaseException:
            self.down()
            raise
        if not self.detach:
            atexit.register(self.down)
        return self

    def start_emulator(self) -> None:
        command = [*netns_exec(self.router_namespace), sys.executable, "-m", "palpation_ros.sites.link",
                   "--control", str(self.control_path), "--seed", str(self.seed),
                   "--settings", json.dumps(dataclasses.asdict(self.initial_settings))]
        for site in SITES:
            command += ["--tap", f"{site}:{self.interfaces[site]}:{self.namespaces[site]}"]
        for namespace in [*self.namespaces.values(), self.router_namespace]:
            command += ["--cleanup", namespace]
        if not self.detach:
            command += ["--owner-pid", str(os.getpid())]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(PACKAGE_ROOT), os.environ.get("PYTHONPATH")])))
        with open(self.log_path, "wb") as log:
            # Its own session, so a signal to the owner's process group leaves it alive to clean up.
            self.emulator = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                             env=env, start_new_session=True)
        self.emulator_pid = self.emulator.pid
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if self.emulator.poll() is not None:
                raise SiteNetworkError(f"the link emulator exited with status {self.emulator.returncode}: "
                                       f"{self.log_path.read_text().strip()[-2000:]}")
            try:
                request(self.control_path, "state", timeout_s=1.0)
                return
            except OSError:
                if time.monotonic() > deadline:
                    raise SiteNetworkError(f"the link emulator did not answer within {START_TIMEOUT_S} s "
                                           f"(log: {self.log_path})") from None
                time.sleep(0.05)

    def write_state(self) -> None:
        state = {"name": self.name, "subnet": str(self.subnet), "seed": self.seed, "detach": self.detach,
                 "owner_pid": None if self.detach else os.getpid(), "emulator_pid": self.emulator_pid}
        self.state_file.write_text(json.dumps(state))

    def down(self) -> None:
        """Stop the emulator and delete the namespaces; safe to call again or when already down."""
        atexit.unregister(self.down)
        if self.emulator_pid and is_emulator(self.emulator_pid):
            try:
                request(self.control_path, "stop", timeout_s=1.0)
            except (OSError, ValueError):
                os.kill(self.emulator_pid, signal.SIGTERM)
            self.wait_for_exit(self.emulator_pid)
        self.emulator_pid = None
        present = existing_namespaces()
        for namespace in [*self.namespaces.values(), self.router_namespace]:
            if namespace in present:
                ip("netns", "delete", namespace)
        for path in (self.state_file, self.control_path):
            path.unlink(missing_ok=True)

    def wait_for_exit(self, pid: int) -> None:
        deadline = time.monotonic() + STOP_TIMEOUT_S
        while process_alive(pid):
            if self.emulator is not None and self.emulator.pid == pid and self.emulator.poll() is not None:
                return
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                deadline += STOP_TIMEOUT_S
            time.sleep(0.02)

    def remove_stale(self) -> None:
        """Remove what a run of the same name left behind; refuse if that run is still alive."""
        if self.state_file.exists():
            stale = json.loads(self.state_file.read_text())
            pid = stale.get("emulator_pid")
            if pid and process_alive(pid) and emulator_answers(self.control_path):
                raise SiteNetworkError(f"site network '{self.name}' is already up (emulator pid {pid}, owner pid "
                                       f"{stale.get('owner_pid')}); `palpation sites down --name {self.name}` removes it")
            self.emulator_pid = pid
        self.down()

    @classmethod
    def attach(cls, name: str = DEFAULT_NAME) -> SiteNetwork:
        """The running network of this name (made by another process, e.g. ``palpation sites up``)."""
        state_file = STATE_DIR / f"{name}.json"
        if not state_file.exists():
            raise ValueError(f"site network '{name}' is not up (no {state_file}); `palpation sites up` makes it")
        state = json.loads(state_file.read_text())
        network = cls(name, state["subnet"], seed=state["seed"], detach=state["detach"])
        network.emulator_pid = state["emulator_pid"]
        return network

    def __enter__(self) -> SiteNetwork:
        return self.up()

    def __exit__(self, *exc) -> None:
        self.down()

    # -- the link -------------------------------------------------------------------------------

    def request(self, command: str, **fields) -> dict:
        try:
            return request(self.control_path, command, **fields)
        except OSError as err:
            raise SiteNetworkError(f"site network '{self.name}': its link emulator does not answer ({err})") from None

    def state(self) -> dict:
        """Settings, link up or down, counters, and where each site lives."""
        return {"name": self.name, "sites": {site: {"namespace": self.namespaces[site], "address": self.addresses[site],
                                                    "interface": self.interfaces[site]} for site in SITES},
                **self.request("state")}

    def counters(self) -> dict:
        """Per direction (``console_to_robot``, ``robot_to_console``): frames and bytes (Ethernet frames,
        headers included) that entered the link, were delivered, lost at random, dropped while the
        link was down, or dropped by a full queue; and the frames queued now."""
        return self.request("state")["counters"]

    def set(self, **changes) -> LinkSettings:
        """Change ``delay_ms``, ``jitter_ms``, ``loss`` (fraction), ``rate_mbit``, ``limit_packets``
        while running; unnamed settings keep their values. Returns the settings now in force."""
        LinkSettings().changed(**changes)  # a clear error for a bad name or value before it is sent
        return LinkSettings(**self.request("set", **changes)["settings"])

    def settings(self) -> LinkSettings:
        return LinkSettings(**self.request("state")["settings"])

    def outage(self, seconds: float) -> None:
        """Take the link down now; it comes back by itself after ``seconds``."""
        self.request("outage", seconds=seconds)

    def set_link_up(self, up: bool) -> None:
        """Take the link down (until set up again) or bring it up (ending any outage)."""
        self.request("link", up=up)


def take_down(name: str = DEFAULT_NAME) -> None:
    """Take down the network of this name, whether it runs or was left behind by a killed run."""
    try:
        network = SiteNetwork.attach(name)
    except ValueError:  # no state file: there may still be namespaces of that name
        network = SiteNetwork(name)
    network.down()


def emulator_answers(control_path: Path) -> bool:
    try:
        request(control_path, "state", timeout_s=1.0)
        return True
    except (OSError, ValueError):
        return False


def is_emulator(pid: int) -> bool:
    """Whether the process is a link emulator (and not an unrelated process that reused the pid)."""
    try:
        return b"palpation_ros.sites.link" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
