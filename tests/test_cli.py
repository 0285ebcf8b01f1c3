"""The `palpation` command as a user runs it: real subprocesses, real outputs."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image


def palpation(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_help_lists_the_subcommands():
    result = palpation("--help")
    assert result.returncode == 0
    for name in ("sim", "snapshot", "bench"):
        assert name in result.stdout


def test_unknown_phantom_is_a_clear_error():
    result = palpation("sim", "--phantom", "nope", "--duration", "1")
    assert result.returncode == 2
    assert "palpation sim: error: unknown phantom 'nope'" in result.stderr
    assert "Traceback" not in result.stderr


def test_sim_json_summary():
    result = palpation("sim", "--program", "free_space", "--duration", "2", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["duration_s"] > 1.99
    assert summary["tracking_rms_m"] < 0.002
    assert summary["tactile_readings"] == 200


def test_bench_sim_json_has_the_realtime_factor_and_parts():
    result = palpation("bench", "sim", "--duration", "2", "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["realtime_factor"] > 0 and report["steps"] == 2000
    assert set(report["part_step_us"]) == {"demonstrator", "wall", "leader", "follower", "tactile"}
    parts = sum(report["part_step_us"].values())
    assert 0.5 * report["step_us"] < parts <= report["step_us"] * 1.01


def test_snapshot_renders_a_png(tmp_path):
    out = tmp_path / "scene.png"
    result = palpation("snapshot", "--phantom", "breast_dome", "--time", "0.5", "--width", "320", "--height", "240",
                       "--out", str(out))
    assert result.returncode == 0, result.stderr
    image = np.asarray(Image.open(out))
    assert image.shape == (240, 320, 3)
    assert image.std() > 10  # a scene, not a blank frame


COMMON_LAUNCH_FLAGS = {"--duration", "--bag", "--phantom", "--params-file", "--domain-id", "--network", "--log-dir",
                       "--start-timeout", "--stop-timeout", "--site", "--peer", "--emulated-sites", "--console-bag",
                       "--link-delay", "--link-jitter", "--link-loss", "--link-rate", "--view", "--view-port",
                       "--view-bind", "--process-per-node", "--robot-clock-offset", "--map"}
SCENARIO_FLAGS = {
    "teleop": {"--seed", "--operator"},
    "heart": {"--data", "--model", "--loop", "--train-samples", "--score-after", "--score-for"},
    "replay": {"--model", "--demo", "--points", "--seed"},
    "explore": {"--actions", "--samples", "--classes", "--result", "--save", "--seed"},
    "examine": {"--strategy", "--report", "--seed"},
}


@pytest.mark.parametrize("scenario", sorted(SCENARIO_FLAGS))
def test_launch_help_lists_the_scenarios_own_flags_only(scenario):
    result = palpation("launch", scenario, "--help")
    assert result.returncode == 0, result.stderr
    listed = set(re.findall(r"^  (--[\w-]+)", result.stdout, re.MULTILINE))  # the option lines, not their help
    assert listed == COMMON_LAUNCH_FLAGS | SCENARIO_FLAGS[scenario]


def test_a_robot_clock_offset_needs_the_emulated_sites_and_a_number():
    alone = palpation("launch", "teleop", "--robot-clock-offset", "250", "--duration", "1")
    assert alone.returncode != 0 and "Traceback" not in alone.stderr
    assert "--robot-clock-offset" in alone.stderr and "need --emulated-sites" in alone.stderr, alone.stderr
    if os.geteuid() == 0:  # past the emulated sites' own check (root), the offset itself is checked
        nan = palpation("launch", "teleop", "--emulated-sites", "--robot-clock-offset", "nan", "--duration", "1")
        assert nan.returncode != 0 and "Traceback" not in nan.stderr
        assert "a clock offset must be a finite number of ms, got nan" in nan.stderr, nan.stderr


def test_a_site_is_not_opened_to_the_network():
    """A site discovers this machine and its peer only (LOCALHOST, static peers): --network would
    contradict it, and the two ranges' Fast DDS profiles differ (config/fastdds_network.xml)."""
    result = palpation("launch", "teleop", "--site", "robot", "--peer", "10.213.0.1", "--network", "--duration", "1")
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert "--network does not go with --site and --peer" in result.stderr, result.stderr


def test_launch_teleop_rejects_a_heart_flag():
    result = palpation("launch", "teleop", "--model", "tcn", "--duration", "1")
    assert result.returncode == 2
    assert "palpation launch teleop: error: unrecognized arguments: --model tcn" in result.stderr
    assert "Traceback" not in result.stderr


TRUNCATED_MODEL_FILE = (Path(__file__).parents[1] / "models" / "path_tcn.pt").read_bytes()[:300]  # a copy cut short
# A file a user hands in that does not parse: the command taking it, its name and bytes, and what the one error
# line says after "palpation <command>: error: <path>".
MALFORMED_FILES = {
    "phantom": (["snapshot", "--phantom"], "lumpy.yaml", b"description: a lump\nshape: [unclosed\n",
                ":3:1: cannot parse YAML: expected ',' or ']', but got '<stream end>' "
                "(while parsing a flow sequence at line 2, column 8)"),
    "params": (["sim", "--duration", "1", "--params-file"], "teleop.yaml",
               b"/**:\n  ros__parameters:\n    phantom: silicone_block\n   seed: 3\n",
               ":4:4: cannot parse YAML: expected <block end>, but found '<block mapping start>' "
               "(while parsing a block mapping at line 2, column 3)"),
    "launch params": (["launch", "teleop", "--duration", "1", "--params-file"], "teleop.yaml",
                      b"/**:\n  ros__parameters:\n    phantom: [unclosed\n",
                      ":4:1: cannot parse YAML: expected ',' or ']', but got '<stream end>' "
                      "(while parsing a flow sequence at line 3, column 14)"),
    "heart csv": (["heart", "eval", "--data"], "poi.csv", b't,x,y,z\n0,1,2,3\n0.04,1,"2"3,3\n',
                  ":3: cannot parse CSV: ',' expected after '\"'"),
    "truncated model": (["evaluate", "--bags", "no_bags", "--model"], "path.pt", TRUNCATED_MODEL_FILE,
                        ": not a readable path model file (RuntimeError: PytorchStreamReader failed reading zip "
                        "archive: failed finding central directory)"),
}


@pytest.mark.parametrize("case", MALFORMED_FILES)
def test_a_malformed_file_is_one_error_line_naming_it(tmp_path, case):
    command, name, content, message = MALFORMED_FILES[case]
    path = tmp_path / name
    path.write_bytes(content)
    result = palpation(*command, str(path), timeout=60)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if ": error: " in line]
    assert errors == [f"palpation {command[0]}: error: {path}{message}"], result.stderr
    assert result.stderr.rstrip("\n").endswith(errors[0])  # the last line, after any progress bar or banner
