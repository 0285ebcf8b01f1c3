"""``palpation launch replay`` end to end: demonstrations → a tiny path model → the follower replays it.

Three short scripted demonstrations and a two-epoch TCN make a model file as a user makes one (the
ones tests/test_learning.py reads, tests/conftest.py); the launch rolls out a short path from one
demonstration's first window, the follower (replay mode) executes it, and the run ends on its own
when the follower reports the path done or aborted.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from palpation_ros.bags.reader import read_messages
from palpation_ros.phantoms.phantom import Phantom

from domains import domain_id

POINTS = 80  # 4 s of path at the seed's 20 Hz
DOMAIN_ID = str(domain_id(__name__))


def palpation(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.fixture(scope="module")
def model_and_demo(demos, model_file):
    """tests/conftest.py's tiny model and the last of its demonstrations."""
    return model_file, sorted(demos.iterdir())[-1]


def test_launch_replay_rolls_out_executes_records_and_ends_by_itself(model_and_demo, tmp_path):
    model, demo = model_and_demo
    bag = tmp_path / "replay"
    result = palpation("launch", "replay", "--model", str(model), "--demo", str(demo), "--points", str(POINTS),
                       "--bag", str(bag), "--duration", "120", "--domain-id", DOMAIN_ID)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert f"published {POINTS} poses" in result.stdout
    assert "the follower's replay is done" in result.stdout or "the follower's replay is aborted" in result.stdout, \
        result.stdout[-3000:]
    messages: dict[str, list] = {}
    for m in read_messages(bag, ["/path/generated", "/follower/path_status", "/follower/ee_pose",
                                 "/follower/contact_wrench"], decode=True):
        stamp = m.decoded.header.stamp if hasattr(m.decoded, "header") else None
        messages.setdefault(m.topic, []).append((stamp.sec + 1e-9 * stamp.nanosec if stamp else None, m.decoded))
    (_, path), = messages["/path/generated"]
    assert len(path.poses) == POINTS and path.header.frame_id == "phantom"
    states = [json.loads(m.data) for _, m in messages["/follower/path_status"]]
    assert [s["state"] for s in states][-3:-1] == ["approaching", "executing"], states
    final = states[-1]
    forces = np.array([np.linalg.norm([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z])
                       for _, m in messages["/follower/contact_wrench"]])
    assert forces.max() < 15.0 * 1.2, "the replay never pressed far beyond the force limit"
    if final["state"] == "done":  # the pad followed the rolled-out path in the world
        phantom = Phantom.load("silicone_block")
        target = phantom.to_world(np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                                            for p in path.poses]))
        times = final["start_s"] + 0.05 * np.arange(POINTS)
        poses = [(t, np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z]))
                 for t, m in messages["/follower/ee_pose"] if final["start_s"] <= t <= final["end_s"]]
        errors = [np.linalg.norm(p - target[min(np.searchsorted(times, t), POINTS - 1)]) for t, p in poses]
        print(f"replay over the graph: {len(poses)} poses while executing, tracking RMS "
              f"{1e3 * np.sqrt(np.mean(np.square(errors))):.2f} mm, max force {forces.max():.2f} N")
        assert np.sqrt(np.mean(np.square(errors))) < 0.004


def test_launch_replay_names_what_is_missing(model_and_demo, tmp_path):
    model, _ = model_and_demo
    result = palpation("launch", "replay", "--model", str(model), "--domain-id", DOMAIN_ID)
    assert result.returncode == 2 and "needs --demo" in result.stderr
    result = palpation("launch", "replay", "--model", str(tmp_path / "none.pt"), "--demo", str(tmp_path),
                       "--domain-id", DOMAIN_ID)
    assert result.returncode == 2 and "none.pt does not exist" in result.stderr
