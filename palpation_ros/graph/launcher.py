"""Start a scenario's nodes as processes, watch them, stop them in order (plain Python, no rclpy).

Each node runs as ``<python> -m palpation_ros.nodes.<node> --ros-args --params-file F -p <node>:k:=v ...``
(a site's nodes together, as by default: ``-m palpation_ros.nodes <node> <node> ...``)
in its own process group (a Ctrl-C in the terminal reaches only the launcher, which then stops the
nodes in order), with its stdout and stderr in ``<log_dir>/<name>.log`` (an operator's node, which
has the terminal, is the exception: ``NodeSpec.terminal``). On Linux each child also
gets SIGTERM if the launcher itself dies (``PR_SET_PDEATHSIG``), so a killed launcher leaves no
orphans.

- :meth:`Launcher.prestart`: every process spawned at once, each held at its start gate
  (``palpation_ros/start_gate.py``) once it has imported its modules: those imports (1-5 s a process
  here) overlap one another and the graph's start, which keeps its order.
- :meth:`Launcher.start`: the recorder first (when recording), then the scenario's nodes in order;
  each process is let through its gate in turn, and after each, ``ready(spec)`` (a callable the caller
  supplies, e.g. "its topics have a publisher and the recorder subscribed to them") is polled until
  it reports nothing missing.
- :meth:`Launcher.poll`: the first node that exited on its own (None while all run).
- :meth:`Launcher.stop`: SIGINT to each producer in reverse start order, waiting for each; then the recorder, so the
  bag is finalised after the last message; SIGTERM after ``stop_timeout_s``, SIGKILL after another
  (after a node died: the producers together, SIGKILL after ``DIED_STOP_TIMEOUT_S``). A process still
  at its gate never joined the graph: it is killed at once.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import yaml

from palpation_ros.graph.logs import tail
from palpation_ros.graph.scenarios import RECORDER, NodeSpec
from palpation_ros.start_gate import GATE_FD_ENV

POLL_S = 0.05
# Fast DDS's profile for each discovery range (network or not), from config/: deep shared memory for a
# stalled reader and 50 ms heartbeats for lossy links; config/fastdds.xml says why, with the figures.
FASTDDS_PROFILES = {False: "fastdds.xml", True: "fastdds_network.xml"}
FASTDDS_PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"  # Fast DDS 2.x's name for it
STOP_TIMEOUT_S = 5.0
# After a node died: the producers' escalation step (the run is lost anyway; the launcher should be gone
# at once). Once, after the follower was SIGKILLed, a node ignored SIGINT and SIGTERM until SIGKILL
# (10.3 s with 5 s steps); FastDDS reports peers blocking on the shared memory a killed process left
# behind (eProsima/Fast-DDS#1144), which is the likely cause. Stopping takes 0.1-0.4 s otherwise.
DIED_STOP_TIMEOUT_S = 0.4
LAUNCHER_PID_ENV = "PALPATION_LAUNCHER_PID"
WAITING_REPORT_S = 5.0  # while starting: say what is still missing this often

# Runs in the child before the node: ask the kernel for SIGTERM when the launcher dies, then become the
# node (exec keeps the pid, the process group and the death signal).
_CHILD_WRAPPER = (
    "import ctypes, os, signal, sys\n"
    f"ppid = int(os.environ.pop('{LAUNCHER_PID_ENV}', '0'))\n"
    "try:\n"
    "    ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG\n"
    "except (OSError, AttributeError):\n"
    "    pass\n"
    "if ppid and os.getppid() != ppid:\n"
    "    sys.exit(143)  # the launcher is already gone\n"
    "os.execv(sys.executable, [sys.executable, '-m'] + sys.argv[1:])\n"
)


def graph_env(domain_id: int | None = None, network: bool = False, base: dict | None = None) -> dict[str, str]:
    """The environment of every node: ROS_DOMAIN_ID (given, else the caller's, else 0), discovery
    kept on this machine unless ``network``, and the project's Fast DDS profile for that range
    unless the caller has a profile of their own.

    On this machine the profile (config/fastdds.xml) binds DDS to loopback and shared memory and
    discovers by unicast to 127.0.0.1; ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT leaves that to
    it, where LOCALHOST would make rmw_fastrtps add a UDPv4 transport on every interface (0.0.0.0
    and the external address). With a profile of the caller's own, LOCALHOST is what keeps
    discovery here. ``network``: SUBNET and config/fastdds_network.xml, every interface."""
    from palpation_ros.config import config_dir

    env = dict(os.environ if base is None else base)
    if domain_id is None:
        domain_id = int(env.get("ROS_DOMAIN_ID") or 0)
    if not 0 <= int(domain_id) <= 232:
        raise ValueError(f"ROS domain id must be 0..232, not {domain_id}")
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range below decides
    if not network:
        env.pop("ROS_STATIC_PEERS", None)  # the caller's peers would be reached (a site sets its own)
    # A profile of the caller's own, not one of ours handed down (a launch started by bench graph).
    ours = {str(config_dir() / name) for name in (*FASTDDS_PROFILES.values(), "fastdds_site.xml")}
    own_profile = env.get(FASTDDS_PROFILE_VARIABLE, "") not in ("", *ours)
    if network:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    else:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST" if own_profile else "SYSTEM_DEFAULT"
    if not own_profile:
        env[FASTDDS_PROFILE_VARIABLE] = str(config_dir() / FASTDDS_PROFILES[network])
    env["PYTHONUNBUFFERED"] = "1"
    # Each node is one process on a machine of a few cores: numpy's OpenBLAS threads there only wait
    # for each other (a 256-cell Cholesky took 67 ms with 2 threads on a loaded 2-core VM, ~1 ms with one).
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def ros_value(value) -> str:
    """A parameter value as ``-p name:=<value>`` text (YAML, as rcl parses it)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(ros_value(v) if not isinstance(v, str) else _quoted(v) for v in value) + "]"
    text = str(value)
    return text if yaml.safe_load(text) == text and "," not in text else _quoted(text)


def _quoted(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


class NodeDied(RuntimeError):
    def __init__(self, node: "NodeProcess"):
        self.node = node
        super().__init__(node.death_report())


class StartTimeout(RuntimeError):
    pass


@dataclass
class NodeProcess:
    spec: NodeSpec
    command: list[str]
    log_path: Path
    popen: subprocess.Popen | None = None
    started_s: float = 0.0
    stopping: bool = False
    stop_asked_s: float | None = None  # when the launcher sent it SIGINT (s, monotonic)
    ended_s: float | None = None
    escalated: list[str] = field(default_factory=list)
    gate: int | None = None  # the write end of its start gate's pipe while it waits there
    released: bool = False  # let through its gate: it joins (or joined) the graph

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def pid(self) -> int | None:
        return None if self.popen is None else self.popen.pid

    @property
    def returncode(self) -> int | None:
        return None if self.popen is None else self.popen.poll()

    def alive(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def signal(self, signum: int) -> None:
        if self.alive():
            try:
                self.popen.send_signal(signum)
            except ProcessLookupError:
                pass

    def exit_text(self) -> str:
        """Its exit code, with the signals its stop needed beyond SIGINT ("exit code -9 after SIGKILL")."""
        return f"exit code {self.returncode}" + (f" after {', '.join(self.escalated)}" if self.escalated else "")

    @property
    def stop_s(self) -> float | None:
        """From the launcher's SIGINT to the process's end (s); None if it was not asked to stop."""
        if self.stop_asked_s is None or self.ended_s is None:
            return None
        return self.ended_s - self.stop_asked_s

    def death_report(self, lines: int = 15) -> str:
        code = self.returncode
        how = f"killed by {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
        last = tail(self.log_path, lines)
        body = "\n".join(f"    {line}" for line in last) if last else "    (its log is empty)"
        what = f"process {self.name} ({', '.join(self.spec.node_names)})" if self.spec.parts else f"node {self.name}"
        return (f"{what} (pid {self.pid}) died unexpectedly ({how}); last {len(last)} lines of "
                f"{self.log_path}:\n{body}")


class Launcher:
    """The processes of one run. ``specs`` in start order; ``recorder`` (optional) starts first and
    stops last."""

    def __init__(self, specs: Iterable[NodeSpec], log_dir: str | Path, params_file: str | Path | None = None,
                 env: dict[str, str] | None = None, recorder: NodeSpec | None = None,
                 stop_timeout_s: float = STOP_TIMEOUT_S, poll_s: float = POLL_S,
                 say: Callable[[str], None] | None = None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.params_file = None if params_file is None else Path(params_file)
        if self.params_file is not None and not self.params_file.is_file():
            raise FileNotFoundError(f"params file not found: {self.params_file}")
        self.env = dict(graph_env() if env is None else env)
        self.stop_timeout_s, self.poll_s = stop_timeout_s, poll_s
        self.say = say or (lambda text: print(text, flush=True))
        self.recorder_spec = recorder
        ordered = ([recorder] if recorder is not None else []) + list(specs)
        names = [s.name for s in ordered]
        if len(set(names)) != len(names):
            raise ValueError(f"node names must be unique: {names}")
        self.nodes = [NodeProcess(s, self.command(s), self.log_dir / f"{s.name}.log") for s in ordered]
        self._log_files = []

    # -- commands ----------------------------------------------------------------------------------
    def command(self, spec: NodeSpec) -> list[str]:
        """The node's command line (as run after the death-signal wrapper); a process of several nodes
        (``spec.parts``) names them before ``--ros-args`` and takes each one's parameters."""
        parts = spec.parts or (spec,)
        args = [sys.executable, "-m", spec.module, *(p.node or p.name for p in spec.parts), "--ros-args"]
        if self.params_file is not None:
            args += ["--params-file", str(self.params_file)]
        if spec.params_files:
            from palpation_ros.config import config_dir

            for name in spec.params_files:  # later files win over earlier ones
                args += ["--params-file", str(config_dir() / name)]
        for part in parts:
            # Qualified by the node's name: rcl lets a params file's node section win over an unqualified
            # -p (which is "/**"), so a scenario's override must name the node to take effect.
            params = dict(part.params)
            if self.recorder_spec is not None and part is not self.recorder_spec:
                # A fixed-rate node's first tick waits until the recorder's subscriptions are matched too:
                # its graph view may not show them yet when the other subscribers match (nodes without
                # a fixed-rate loop do not declare the parameter, and ROS ignores it for them).
                params.setdefault("wait_for_subscriber_nodes", self.recorder_spec.node or self.recorder_spec.name)
            for name, value in params.items():
                args += ["-p", f"{part.node or part.name}:{name}:={ros_value(value)}"]
        return args

    def _spawn_args(self, node: NodeProcess) -> list[str]:
        if sys.platform.startswith("linux"):
            return [sys.executable, "-c", _CHILD_WRAPPER] + node.command[2:]
        return node.command

    # -- start -------------------------------------------------------------------------------------
    def node(self, name: str) -> NodeProcess:
        for n in self.nodes:
            if n.name == name:
                return n
        raise KeyError(name)

    @property
    def recorder(self) -> NodeProcess | None:
        return next((n for n in self.nodes if n.name == RECORDER), None)

    def spawn(self, node: NodeProcess) -> None:
        """Start the node's process, held at its start gate (``release`` lets it through)."""
        log = open(node.log_path, "ab", buffering=0)
        self._log_files.append(log)
        gate_read, node.gate = os.pipe()
        env = {**self.env, LAUNCHER_PID_ENV: str(os.getpid()), GATE_FD_ENV: str(gate_read)}
        terminal = node.spec.terminal  # the operator's node: this terminal, this process group
        # Every other node in a session of its own: Linux shares the CPU between sessions (autogroups)
        # before it looks at nice values, so a node can only be served first (loop_nice) from its
        # own; in the launcher's it would weigh no more than a browser the user opened elsewhere.
        try:
            node.popen = subprocess.Popen(self._spawn_args(node), stdin=None if terminal else subprocess.DEVNULL,
                                          stdout=None if terminal else log, stderr=log, env=env,
                                          start_new_session=not terminal, pass_fds=(gate_read,))
        except OSError:
            os.close(node.gate)
            node.gate = None
            raise
        finally:
            os.close(gate_read)

    def prestart(self) -> None:
        """Spawn every process not spawned yet, each held at its start gate: their imports run meanwhile.
        Not an operator's node: it is in this process group, so a Ctrl-C meant for the launcher would
        reach it while it imports (a traceback, not a stop): it is spawned at its turn."""
        for node in self.nodes:
            if node.popen is None and not node.spec.terminal:
                self.spawn(node)

    def release(self, node: NodeProcess) -> None:
        """Let the node's process through its gate: it joins the graph once its imports are done."""
        try:
            os.write(node.gate, b"1")
        except BrokenPipeError:  # it died at the gate or before: the next poll names it
            pass
        os.close(node.gate)
        node.gate, node.released = None, True
        node.started_s = time.monotonic()
        nodes = f": {', '.join(node.spec.node_names)}" if node.spec.parts else ""
        self.say(f"started {node.name}{nodes} (pid {node.pid}), log {node.log_path}")

    def start(self, ready: Callable[[NodeSpec], list[str]] | None = None, timeout_s: float = 90.0,
              should_stop: Callable[[], bool] | None = None,
              before: Callable[[NodeSpec], list[str]] | None = None) -> bool:
        """Start every node in order (``prestart`` first, if not done yet): let each through its gate;
        after each, wait until ``ready(spec)`` returns [] (what is still missing, as text, otherwise);
        before each, until ``before(spec)`` does (a site waiting for its peer). Raises NodeDied, or
        StartTimeout naming what is missing. Returns False if ``should_stop()`` became true while
        starting (nothing raised)."""
        deadline = time.monotonic() + timeout_s
        self.prestart()
        for node in self.nodes:
            if before is not None and not self.wait(lambda: before(node.spec), deadline, timeout_s, should_stop,
                                                    f"before {node.name} could start"):
                return False
            if node.popen is None:
                self.spawn(node)
            self.release(node)
            if ready is not None and not self.wait(lambda: ready(node.spec), deadline, timeout_s, should_stop,
                                                   f"after {node.name} started"):
                return False
        return True

    def wait(self, missing: Callable[[], list[str]], deadline: float, timeout_s: float,
             should_stop: Callable[[], bool] | None, when: str) -> bool:
        """Poll ``missing()`` until it is empty (True), ``should_stop()`` (False), a node dies
        (NodeDied) or ``deadline`` passes (StartTimeout naming what is missing ``when``). Every
        ``WAITING_REPORT_S`` it says what it still waits for."""
        report_s = time.monotonic() + WAITING_REPORT_S
        while True:
            dead = self.poll()
            if dead is not None:
                raise NodeDied(dead)
            if should_stop is not None and should_stop():
                return False
            still = missing()
            if not still:
                return True
            if time.monotonic() > deadline:
                raise StartTimeout(f"timed out after {timeout_s:.0f} s starting the graph; still missing {when}:\n"
                                   + "\n".join(f"  {m}" for m in still))
            if time.monotonic() > report_s:
                self.say(f"still waiting {when}: " + "; ".join(still))
                report_s = time.monotonic() + WAITING_REPORT_S
            time.sleep(self.poll_s)

    # -- watch -------------------------------------------------------------------------------------
    def poll(self) -> NodeProcess | None:
        """The first node that has exited without being asked to, or None."""
        for node in self.nodes:
            if node.popen is not None and not node.stopping and node.popen.poll() is not None:
                node.ended_s = node.ended_s or time.monotonic()
                return node
        return None

    @property
    def pids(self) -> dict[str, int]:
        return {n.name: n.pid for n in self.nodes if n.pid is not None}

    # -- stop --------------------------------------------------------------------------------------
    def _stop_group(self, group: list[NodeProcess], timeout_s: float,
                    escalation: tuple[int, ...] = (signal.SIGTERM, signal.SIGKILL)) -> None:
        for node in group:
            node.stopping = True
            if node.alive():  # not the one that died
                node.stop_asked_s = time.monotonic()
            node.signal(signal.SIGINT)
        for signum in (*escalation, None):
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline and any(n.alive() for n in group):
                time.sleep(0.01)
                for node in group:  # each one's end to 10 ms, for the summary's stop times
                    if node.ended_s is None and not node.alive():
                        node.ended_s = time.monotonic()
            alive = [n for n in group if n.alive()]
            if not alive or signum is None:
                break
            for node in alive:
                node.escalated.append(signal.Signals(signum).name)
                self.say(f"{node.name} (pid {node.pid}) did not stop within {timeout_s:g} s: "
                         f"sending {signal.Signals(signum).name}")
                node.signal(signum)
        for node in group:
            if node.popen is not None:
                try:
                    node.popen.wait(timeout=1.0)
                except subprocess.TimeoutExpired:
                    pass
                node.ended_s = node.ended_s or time.monotonic()

    def stop(self, at_once: bool = False) -> dict[str, int | None]:
        """Stop the producers one by one in reverse start order (SIGINT, then escalate), then the
        recorder; the exit codes by node.

        Reverse order stops a stream's source before its consumers (the leader before the follower,
        the wall and the demonstrator), so what the source sent last is still received. ``at_once``
        (after a node died: the run is lost anyway, exiting fast matters) signals them together and
        kills after ``DIED_STOP_TIMEOUT_S``; the recorder always gets ``stop_timeout_s`` to close
        the bag."""
        for node in self.nodes:
            if node.gate is not None:  # never joined the graph: nothing of it to stop in order
                node.stopping = True
                node.signal(signal.SIGKILL)
                os.close(node.gate)
                node.gate = None
                node.popen.wait()
        producers = [n for n in self.nodes if n.name != RECORDER and n.released]
        if at_once:
            # Straight to SIGKILL: a node's SIGTERM does what its SIGINT does (it asks the loop to end),
            # so a node that ignored the one (blocked in Fast DDS on a dead peer's shared memory)
            # ignores the other, and waiting on it put a full run's stop at 2.08 s.
            self._stop_group(producers, min(self.stop_timeout_s, DIED_STOP_TIMEOUT_S), escalation=(signal.SIGKILL,))
        else:
            for node in reversed(producers):
                self._stop_group([node], self.stop_timeout_s)
        if self.recorder is not None and self.recorder.released:
            self._stop_group([self.recorder], self.stop_timeout_s)
        for log in self._log_files:
            log.close()
        self._log_files = []
        return {n.name: n.returncode for n in self.nodes if n.released}

    def unclean(self) -> list[str]:
        """Nodes that did not end cleanly when stopped: a non-zero exit code or a needed escalation."""
        out = []
        for n in self.nodes:
            if not n.released or not n.stopping:
                continue
            if n.escalated or n.returncode not in (0, -signal.SIGINT):
                out.append(f"{n.name}: {n.exit_text()}")
        return out

    def __enter__(self) -> "Launcher":
        return self

    def __exit__(self, *exc) -> None:
        if any(n.alive() for n in self.nodes):
            self.stop()
