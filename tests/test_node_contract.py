"""The node contract (palpation_ros/ros/node.py) over the nodes' table: every node is a PalpationNode, each
that may share a process runs with all the others in one (``python -m palpation_ros.nodes``, real rclpy
and DDS: they start, show on the graph, and stop cleanly on SIGINT with their totals), each that may not
is refused in one line naming it and why, and the scenarios compose only nodes that may share."""
import ast
import dataclasses
import importlib
import os
import pty
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import rclpy

from palpation_ros.config import config_dir
from palpation_ros.graph import scenarios
from palpation_ros.nodes import names, node_class
from palpation_ros.ros.node import PalpationNode, composition_refusals, contract_violations
from palpation_ros.ros.params import ConfigParameters

from domains import domain_id

ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT_S = 60.0


def env() -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id(__name__)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1")


def solo() -> dict[str, str]:
    """The nodes that may not share a process, with their reasons."""
    return {name: node_class(name).solo_reason for name in names() if node_class(name).solo_reason is not None}


def free_port_pair() -> int:
    """A port p with p + 1 free too (the viewer's web page and its gRPC server)."""
    for _ in range(50):
        with socket.socket() as first:
            first.bind(("127.0.0.1", 0))
            port = first.getsockname()[1]
            with socket.socket() as second:
                try:
                    second.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
        return port
    raise RuntimeError("no two adjacent free ports")


@pytest.fixture(scope="module")
def probe():
    os.environ.update(ROS_DOMAIN_ID=str(domain_id(__name__)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    rclpy.init()
    node = rclpy.create_node("contract_probe")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_every_node_of_the_table_is_a_palpation_node_saying_whether_it_may_share_a_process():
    for name in names():
        cls = node_class(name)
        assert issubclass(cls, PalpationNode), name
        assert cls.solo_reason is None or (isinstance(cls.solo_reason, str) and cls.solo_reason.strip()
                                           and "\n" not in cls.solo_reason), name
    assert set(solo()) == {"recorder", "bag_player"}  # the others share a process (the next test)


def test_the_scenarios_compose_only_nodes_that_may_share_a_process():
    specs = [spec for scenario in scenarios.SCENARIOS.values() for spec in scenario.nodes]
    specs += [value for value in vars(scenarios).values() if isinstance(value, scenarios.NodeSpec)]
    composed = {spec.node or spec.name for spec in specs if spec.composable}
    assert composed and not composed & set(solo()), composed & set(solo())
    assert not composition_refusals([node_class(name) for name in sorted(composed)])


def test_each_node_that_may_not_share_a_process_is_refused_in_one_line():
    refused = solo()
    result = subprocess.run([sys.executable, "-m", "palpation_ros.nodes", *refused, "wall_model"], cwd=ROOT,
                            env=env(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.splitlines() == [f"error: {name} cannot share a process with other nodes: {reason}"
                                          for name, reason in refused.items()]


def test_a_node_breaking_the_contract_is_named(probe):
    """What ``ros/process.spin`` refuses to run: a loop that is no FixedRateLoop (the bag player's
    ``loop`` parameter was once its ``self.loop``), a task without a solo_reason, a plain rclpy node."""

    class Player(PalpationNode):
        pass

    node = Player("contract_breaker")
    plain = rclpy.create_node("plain_node")
    try:
        node.loop, node.task = True, lambda: None
        assert contract_violations(node) == [
            "contract_breaker.loop is a bool, not a FixedRateLoop or None",
            "contract_breaker has a task, which holds the process's thread, but no solo_reason"]
        assert contract_violations(plain) == ["plain_node is not a PalpationNode (palpation_ros/ros/node.py)"]
    finally:
        node.destroy_node()
        plain.destroy_node()


def declared_configs() -> dict[str, type]:
    """The config dataclasses the nodes declare parameters from (``ConfigParameters(self, <class>...)``)."""
    found = {}
    for name in names():
        module = importlib.import_module(f"palpation_ros.nodes.{name}")
        for call in ast.walk(ast.parse(Path(module.__file__).read_text())):
            if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "ConfigParameters":
                found[call.args[1].id] = getattr(module, call.args[1].id)
    return found


def test_a_config_parameter_is_declared_with_its_fields_description(probe):
    """The description ``ros2 param describe`` shows is the dataclass field's (config.param), for every
    config a node declares from; a field without one is refused, naming it."""
    configs = declared_configs()
    assert {"PandaConfig", "PadConfig", "FollowerGains", "WallConfig", "ExaminerConfig", "LeaderConfig"} <= set(configs)
    for cls in configs.values():
        node = PalpationNode(f"described_{cls.__name__.lower()}")
        try:
            ConfigParameters(node, cls)
            for field in dataclasses.fields(cls):
                assert node.describe_parameter(field.name).description == field.metadata["description"], field.name
        finally:
            node.destroy_node()

    @dataclasses.dataclass(frozen=True)
    class Bare:
        gain: float = 1.0

    node = PalpationNode("undescribed")
    try:
        with pytest.raises(ValueError, match="Bare.gain has no description"):
            ConfigParameters(node, Bare)
    finally:
        node.destroy_node()


def test_every_node_that_may_share_a_process_runs_with_the_others_in_one(probe):
    """All of them in one process, as the launcher composes a site's nodes, with the teleop params
    file (the keyboard operator's workspace needs its ready pose) and a terminal (a pty) for the
    keyboard operator: each shows on the graph, the process stops on SIGINT with exit status 0, and
    each node logged its totals on the way out (the contract's diagnostics and close)."""
    shared = [name for name in names() if name not in solo()]
    terminal, terminal_end = pty.openpty()
    command = [sys.executable, "-m", "palpation_ros.nodes", *shared, "--ros-args",
               "--params-file", str(config_dir() / "teleop.yaml"), "-p", f"viewer:port:={free_port_pair()}",
               "-p", "explorer:phantom:=training_phantom_1"]  # teleop.yaml's phantom has one class of site
    process = subprocess.Popen(command, cwd=ROOT, env=env(), stdin=terminal_end, stdout=terminal_end,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    os.close(terminal_end)
    screen = threading.Thread(target=lambda: drain(terminal), daemon=True)  # the operator's screen, unread
    screen.start()
    log: list[str] = []
    reader = threading.Thread(target=lambda: log.extend(process.stderr), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        seen: set[str] = set()
        while time.monotonic() < deadline and process.poll() is None and not set(shared) <= seen:
            seen = set(probe.get_node_names())
            time.sleep(0.2)
        assert set(shared) <= seen, (sorted(set(shared) - seen), "".join(log)[-3000:])
        time.sleep(1.0)  # running, not only built
        assert process.poll() is None, "".join(log)[-3000:]
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        os.close(terminal)
    reader.join(10)
    text = "".join(log)
    assert code == 0, text[-3000:]
    assert "Traceback" not in text, text[-3000:]
    logged_totals = {name for name in shared if f"[{name}]: totals: " in text}
    assert logged_totals == set(shared), sorted(set(shared) - logged_totals)


def drain(fd: int) -> None:
    try:
        while os.read(fd, 65536):
            pass
    except OSError:  # closed
        pass
