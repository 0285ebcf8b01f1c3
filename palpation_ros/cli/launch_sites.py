"""``palpation launch <scenario> --emulated-sites``: both sites of a scenario on this machine.

It makes the two site namespaces and the emulated link (``sites/network.py``), then runs in each
namespace the command a user runs on a computer of that site: ``palpation launch <scenario> --site S
--peer <the other's address>``. Their output comes through here, each line marked with its site.
The run counts from the moment both sites say they run; at its end (``--duration``, Ctrl-C, or a
site that stopped) the console stops first, then the robot, whose recorder closes the bag last, as a
lab would shut down. The namespaces and the link go with this command, however it ends.

With an operator at the console (``--operator keyboard``) the console's launch gets this terminal
as it is (its keys and its screen), and everything else goes to ``<log dir>/sites.log`` (the robot's
lines and this command's own) until the console's launch ends; ``q`` there ends the run.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

RUNNING_MARK = "; running"  # what a site's launch prints once its graph runs
SITE_STOP_TIMEOUT_S = 30.0
SITE_POLL_S = 0.05  # how often the run looks at both sites


def child_argv(args, scenario_flags, site: str, peer: str, log_dir: Path) -> list[str]:
    """The ``palpation launch`` command line of one site, with this run's scenario flags."""
    argv = [sys.executable, "-m", "palpation_ros.cli.main", "launch", args.scenario, "--site", site, "--peer", peer,
            "--log-dir", str(log_dir / site), "--start-timeout", str(args.start_timeout),
            "--stop-timeout", str(args.stop_timeout)]
    for flag, value in (("--phantom", args.phantom), ("--params-file", args.params_file),
                        ("--domain-id", args.domain_id)):
        if value is not None:
            argv += [flag, str(value)]
    if args.process_per_node:
        argv.append("--process-per-node")
    bag = {"robot": args.bag, "console": args.console_bag}[site]
    if bag:
        argv += ["--bag", str(Path(bag).resolve())]
    for names, kwargs in scenario_flags:
        value = getattr(args, kwargs.get("dest") or names[0].lstrip("-").replace("-", "_"))
        if kwargs.get("action") == "store_true":
            argv += [names[0]] if value else []
        elif value is not None:
            argv += [names[0], str(value)]
    return argv


class SiteProcess:
    """One site's ``palpation launch``, its output relayed line by line with the site's name to
    ``out()`` (asked at each line: this command's stdout, or the log while an operator has the
    terminal); with ``terminal`` it has this terminal instead, in this process group (a
    background process group may not read the TTY)."""

    def __init__(self, site: str, command: list[str], out=lambda: sys.stdout, terminal: bool = False,
                 env: dict[str, str] | None = None):
        self.site, self.out = site, out
        self.running = threading.Event()
        self.relay = None
        if terminal:
            self.popen = subprocess.Popen(command, env=env)
            self.running.set()  # its launch says so on the screen it hands over, not to us
            return
        self.popen = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, bufsize=1, process_group=0, env=env)
        self.relay = threading.Thread(target=self._relay, daemon=True)
        self.relay.start()

    def _relay(self) -> None:
        for line in self.popen.stdout:
            if RUNNING_MARK in line:
                self.running.set()
            print(f"[{self.site}] {line.rstrip()}", file=self.out(), flush=True)

    def stop(self, timeout_s: float) -> int:
        """SIGINT (its launch stops its nodes in order), SIGKILL if it does not end; its exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                print(f"the {self.site} site did not stop within {timeout_s:.0f} s: killing it", flush=True)
                self.popen.kill()
                self.popen.wait()
        if self.relay is not None:
            self.relay.join(timeout=2.0)
        return self.popen.returncode


def run_emulated(args, scenario_flags, operator: bool = False) -> int:
    """Both sites of ``args.scenario`` over the emulated link; ``operator``: the console's launch has
    an operator's node, so it gets this terminal."""
    import tempfile

    from palpation_ros.graph.running import StopSignals, run_until
    from palpation_ros.sites.host_clock import offset_env
    from palpation_ros.sites.link import LinkSettings
    from palpation_ros.sites.network import SiteNetwork, SiteNetworkError, unavailable_reason

    reason = unavailable_reason()
    if reason:
        raise ValueError(f"--emulated-sites: {reason}")
    settings = LinkSettings(delay_ms=args.link_delay or 0.0, jitter_ms=args.link_jitter or 0.0,
                            loss=(args.link_loss or 0.0) / 100.0, rate_mbit=args.link_rate or 0.0)
    # Without chrony two computers' clocks differ; this one's sites would share it (sites/host_clock.py).
    robot_env = None if args.robot_clock_offset is None else offset_env(dict(os.environ), args.robot_clock_offset)
    for flag, bag in (("--bag", args.bag), ("--console-bag", args.console_bag)):
        if bag and Path(bag).exists():
            raise ValueError(f"{flag} {Path(bag).resolve()} already exists (the recorder writes a new bag directory)")
    log_dir = Path(args.log_dir).resolve() if args.log_dir else (
        Path(args.bag).resolve().with_name(Path(args.bag).name + ".logs") if args.bag
        else Path(tempfile.mkdtemp(prefix=f"palpation-{args.scenario}-sites-")))
    log = None  # <log dir>/sites.log, once the network is up, with an operator
    handed_over = {"now": False}  # while the console's launch has the terminal, nothing else writes to it

    def out():
        return log if handed_over["now"] else sys.stdout

    def say(text: str) -> None:
        print(text, file=out(), flush=True)

    try:
        network = SiteNetwork(settings=settings).up()
    except SiteNetworkError as err:  # e.g. another emulated run holds the network: a user's error, said plainly
        raise ValueError(f"--emulated-sites: {err}") from None
    status = 0
    with StopSignals() as stop:  # before the sites start: a Ctrl-C then stops them in order
        try:
            if operator:
                log_dir.mkdir(parents=True, exist_ok=True)
                log = open(log_dir / "sites.log", "a")
            say(f"palpation launch {args.scenario} --emulated-sites: console {network.address('console')}, robot "
                f"{network.address('robot')}; link {settings}; change it with palpation sites set")
            if args.robot_clock_offset is not None:
                say(f"the robot site's clock reads {args.robot_clock_offset:+g} ms off the console's (libfaketime)")
            say(f"logs: {log_dir}/console, {log_dir}/robot" + (f"; while the operator has this terminal: {log.name}"
                                                               if operator else ""))
            handed_over["now"] = operator
            sites = {site: SiteProcess(site, [*network.exec_prefix(site), *child_argv(
                args, scenario_flags, site, network.address(other), log_dir)], out,
                terminal=operator and site == "console", env=robot_env if site == "robot" else None)
                for site, other in (("robot", "console"), ("console", "robot"))}
            both_run = []  # when both sites said they run (time.monotonic())

            def began() -> float | None:
                if not both_run and all(s.running.is_set() for s in sites.values()):
                    both_run.append(time.monotonic())
                    say("both sites run")
                return both_run[0] if both_run else None

            def check(elapsed_s: float | None) -> str | None:
                """A site that stopped ends the run (its exit code, the run's status)."""
                nonlocal status
                ended = [s for s in sites.values() if s.popen.poll() is not None]
                if not ended:
                    return None
                # The console's launch has given the terminal back (if the robot's ended first,
                # this goes to the log, and the summary below says the rest once the console is down).
                handed_over["now"] = handed_over["now"] and ended[0].site != "console"
                say(f"the {ended[0].site} site stopped (exit code {ended[0].popen.returncode}): stopping the other")
                status = 1 if ended[0].popen.returncode else 0
                return f"the {ended[0].site} site stopped"

            try:
                run_until(stop, args.duration, SITE_POLL_S, check, began=began)
                if stop.signal is not None:
                    say(f"{stop.name}: stopping both sites")
            finally:
                codes = {site: sites[site].stop(SITE_STOP_TIMEOUT_S) for site in ("console", "robot")}
                handed_over["now"] = False
                counters = network.counters()
            for direction, c in counters.items():
                say(f"link {direction.replace('_', ' ')}: {c['packets']} packets, {c['bytes']} bytes in, "
                    f"{c['delivered_packets']} delivered, {c['lost_packets']} lost, {c['down_packets']} while down")
        finally:
            network.down()  # the namespaces and the link go with this command, however it ends
            if log is not None:
                log.close()
    if any(code not in (0, -signal.SIGINT) for code in codes.values()):
        print("palpation launch: error: exit codes " + ", ".join(f"{k} {v}" for k, v in codes.items()),
              file=sys.stderr, flush=True)
        status = 1
    return status
