"""A person at the controls: ``palpation launch teleop --operator keyboard`` driven through tmux.

- the keys (pure): a tap is one step, a held key (its auto-repeat) moves at the speed, the workspace
  box refuses and says so, the press is released after 1 s without a key, +/- stay under the ceiling;
- the screen (pure): rendered to text without a terminal, the recorder's and follower's diagnostics;
- the real thing: the graph started in a detached tmux session of a fixed size, keys sent as a person
  types them (descend to contact, press, stroke along +y, lift, q); the pane must show the contact
  force rising above 1 N and the taxel map lighting up; the bag, read with rosbags (not the code that
  wrote it), must show the leader moving as the keys asked and the follower touching the phantom;
  ``q`` ends it with exit code 0 and a closed bag;
- the follower's force guard, lowered so that the keyboard's press trips it: the screen says so, and
  home (h) makes the follower follow again;
- the same command without a TTY: a clear error and a non-zero exit before any node starts;
- the operator at the console site of ``--emulated-sites`` (root: network namespaces), and without
  a TTY there a clear error before the network is made.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from palpation_ros.graph.logs import node_log
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.teleoperators.console_screen import GraphStatus, Recording, ScreenModel, ScreenState, render
from palpation_ros.teleoperators.keyboard import PAUSE, QUIT, KeyboardConfig, KeyboardHand, Workspace

from domains import domain_id

DOMAIN_ID = domain_id(__name__)
ROOT = Path(__file__).resolve().parents[1]
CONFIG = KeyboardConfig()
PHANTOM = Phantom.load("silicone_block")
START = PHANTOM.to_world(np.array([[0.0, 0.0, 0.06]]))[0]  # 4 cm above the top (2 cm thick)


def hand() -> KeyboardHand:
    workspace = Workspace(PHANTOM, CONFIG.workspace_margin_m, CONFIG.workspace_below_surface_m,
                          CONFIG.workspace_above_surface_m)
    return KeyboardHand(CONFIG, workspace, START, np.eye(3))


# -- the keys -----------------------------------------------------------------------------------------
def test_a_tap_is_one_step_and_taps_add_up():
    h = hand()
    for k in range(4):
        h.handle("a", 10.0 + k)  # a second apart: four taps
    h.update(20.0)
    assert h.position - START == pytest.approx([0.0, 4 * CONFIG.coarse_step_m, 0.0])
    h.handle("c", 21.0)
    h.handle("s", 22.0)
    assert h.position - START == pytest.approx([-CONFIG.fine_step_m, 4 * CONFIG.coarse_step_m, 0.0])


def test_a_held_key_moves_at_the_speed_until_its_repeats_stop():
    h = hand()
    t = 5.0
    h.handle("d", t)  # the press: one step
    for k in range(1, 31):  # its auto-repeat at 30 Hz for 1 s
        h.update(t + k / 30 - 0.01)
        h.handle("d", t + k / 30)
    h.update(t + 3.0)  # long after the last repeat: stopped
    moved = START[1] - h.position[1]
    expected = CONFIG.coarse_step_m + CONFIG.coarse_speed_m_per_s * (1.0 - 1 / 30 + CONFIG.key_repeat_s)
    assert moved == pytest.approx(expected, rel=0.02)
    assert h.position[[0, 2]] == pytest.approx(START[[0, 2]])


def test_a_move_out_of_the_workspace_is_refused_and_said():
    h = hand()
    for k in range(30):  # 5 mm taps up: the box ends 6 cm above the top, 2 cm above the start
        h.handle("r", float(k))
    height = h.position[2] - START[2]
    assert height == pytest.approx(0.02)
    assert h.message.startswith("refused up 5 mm: z would pass the workspace edge")
    h.handle("f", 100.0)
    assert h.position[2] - START[2] == pytest.approx(0.015) and h.message == "moved down 5 mm"


def test_the_press_ramps_in_and_is_released_after_a_second_without_a_key():
    h = hand()
    h.handle(" ", 0.0)
    h.update(0.5)
    assert h.pressing and h.target().press == pytest.approx(0.5)
    h.handle("+", 0.9)  # any key keeps it
    h.update(1.8)
    assert h.pressing and h.target().press_force_n == pytest.approx(3.5)
    h.update(2.0)
    assert not h.pressing and "no key for 1 s: press released" in h.message
    h.update(3.0)
    assert h.target().press == 0.0


def test_press_force_stays_under_the_ceiling_and_quit_and_pause_go_to_the_caller():
    h = hand()
    for k in range(20):
        h.handle("+", float(k))
    assert h.press_force_n == CONFIG.press_force_max_n and h.message.startswith("refused")
    assert h.handle("p", 30.0) == PAUSE and h.handle("q", 31.0) == QUIT


# -- the terminal -------------------------------------------------------------------------------------
CRASHES = {
    "an exception": "raise RuntimeError('the node crashed')",
    "SIGTERM": "import os, signal; os.kill(os.getpid(), signal.SIGTERM)",
    "SIGHUP": "import os, signal; os.kill(os.getpid(), signal.SIGHUP)",
}


@pytest.mark.parametrize("how", sorted(CRASHES))
def test_the_terminal_is_restored_however_the_operator_ends(how):
    """A process in cbreak mode (RawKeys) on a real pseudo-terminal ends badly: the settings come back."""
    import pty
    import termios

    main, follower = pty.openpty()
    before = termios.tcgetattr(follower)
    code = ("from palpation_ros.teleoperators.terminal import RawKeys\n"
            "import termios, sys\n"
            "keys = RawKeys()\n"
            "assert not termios.tcgetattr(0)[3] & termios.ICANON  # cbreak now\n"
            "print('raw', flush=True)\n" + CRASHES[how])
    # The signals at their default, as in a terminal: under nohup SIGHUP comes in ignored, and the
    # child would outlive its own SIGHUP.
    child = subprocess.run([sys.executable, "-c", code], stdin=follower, stdout=follower, stderr=subprocess.PIPE,
                           env={**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])},
                           timeout=60, preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_DFL))
    assert child.returncode != 0 and b"raw" in os.read(main, 1000), child.stderr
    after = termios.tcgetattr(follower)
    os.close(main)
    os.close(follower)
    assert after[3] & (termios.ICANON | termios.ECHO) == termios.ICANON | termios.ECHO
    assert after == before


# -- the screen ---------------------------------------------------------------------------------------
def screen_text(state: ScreenState) -> str:
    console = Console(width=80, record=True, file=open(os.devnull, "w"))  # fits an 80-column terminal
    console.print(render(state))
    return console.export_text()


def test_the_screen_shows_forces_taxels_recording_and_alerts():
    taxels = np.zeros((4, 6))
    taxels[1:3, 2:4] = 0.3
    graph = GraphStatus()
    graph.status("recorder", 0, "recording 10 topics", {"paused": "false", "/a written": "40", "/b written": "2"}, 0.0)
    graph.status("recorder", 0, "recording 10 topics", {"paused": "false", "/a written": "90", "/b written": "10"}, 2.0)
    graph.status("follower_arm", 1, "holding: leader stream stale", {}, 2.0)
    graph.status("console_link", 0, "link to the robot site at 10.0.0.2 up", {"one_way_ms": "12.50"}, 2.0)
    state = ScreenState(connected=True, pad_xy_mm=(1.0, 2.0), height_mm=-1.5, contact_force_n=3.25,
                        feedback_force_n=np.array([0.0, 0.0, 2.0]), taxels_n=taxels,
                        recording=graph.recording(3.0), link_latency_ms=graph.link_latency_ms,
                        alerts=graph.alerts(3.0), message="moved +y 5 mm")
    text = screen_text(state)
    assert re.search(r"contact force\s+█+.*3\.25 N", text)
    assert "2.00 N  ↑ +z" in text and "-1.5 mm touching" in text
    taxel_rows = [line for line in text.splitlines() if "▓" in line or "▒" in line]
    assert len(taxel_rows) == 2 and all(line.count("▒") + line.count("▓") == 4 for line in taxel_rows)
    assert "REC ●    3.0 s, 100 msgs" in text and "link 12.5 ms" in text
    assert "follower_arm: holding: leader stream stale" in text
    assert graph.alerts(10.0) == ()  # an old warning no longer shows
    graph.status("recorder", 1, "paused", {"paused": "true"}, 4.0)
    assert graph.recording(9.0) == Recording(True, pytest.approx(4.0), 0)


def test_the_screen_says_the_recording_stopped_and_why():
    """A recorder whose bag could not be written says so in /diagnostics (nodes/recorder.py): the
    screen's REC becomes STOPPED with the reason, the time stops counting, the alert names the bag."""
    graph = GraphStatus()
    graph.status("recorder", 0, "recording 10 topics", {"paused": "false", "stopped": "", "/a written": "40"}, 0.0)
    why = "recording stopped: cannot write the bag /tmp/tiny/bag: No space left on device; 0 B free on its disk"
    graph.status("recorder", 2, why, {"paused": "false", "stopped": "disk full", "/a written": "50"}, 2.0)
    assert graph.recording(3.0) == Recording(False, pytest.approx(2.0), 50, "disk full")
    text = screen_text(ScreenState(connected=True, recording=graph.recording(3.5), alerts=graph.alerts(3.5)))
    assert "STOPPED: disk full, 2.0 s" in text and "REC" not in text
    assert "recorder: recording stopped: cannot write the bag" in text and "0 B free on its disk" in text  # the alert


def test_the_screen_model_puts_the_pad_over_the_phantom():
    model = ScreenModel(PHANTOM, CONFIG.press_force_max_n)
    top = PHANTOM.top_z_m
    model.follower_pose(PHANTOM.position_m + [0.01, -0.02, top - PHANTOM.position_m[2] - 0.0015])
    model.leader_m = model.follower_m + [0.0, 0.003, 0.004]
    model.contact(np.array([0.0, 0.0, 9.0]))
    model.taxels(np.ones((4, 6, 3)) * [0.1, 0.0, 0.0])
    h = hand()
    state = model.frame(1.0, h)
    assert state.pad_xy_mm == pytest.approx((10.0, -20.0)) and state.height_mm == pytest.approx(-1.5)
    assert state.tracking_error_mm == pytest.approx(5.0) and state.taxels_n.shape == (4, 6)
    assert state.target_mm == pytest.approx((0.0, 0.0, 40.0)) and state.connected
    assert state.alerts == ("contact force above the press ceiling (8 N)",)
    model.path_status = {"state": "aborted", "reason": "contact force 15.2 N above the 15.0 N limit"}
    assert "aborted its path: contact force 15.2 N" in model.frame(1.1, h).alerts[0]


# -- the real thing, through tmux ---------------------------------------------------------------------
TMUX = shutil.which("tmux")
START_TIMEOUT_S = 150.0


class Pane:
    """A detached tmux session on its own server socket (no other tmux user is touched)."""

    def __init__(self, command: str, tmp: Path):
        self.socket = f"palpation-test-{os.getpid()}"
        self.captures: list[tuple[float, str]] = []
        subprocess.run([TMUX, "-L", self.socket, "-f", "/dev/null", "new-session", "-d", "-s", "op", "-x", "120",
                        "-y", "45", command], check=True, cwd=tmp)

    def tmux(self, *args: str) -> str:
        return subprocess.run([TMUX, "-L", self.socket, *args], capture_output=True, text=True).stdout

    def capture(self) -> str:
        text = self.tmux("capture-pane", "-p", "-t", "op")
        self.captures.append((time.time(), text))
        return text

    def keys(self, *keys: str) -> None:
        self.tmux("send-keys", "-t", "op", "-l", *keys)

    def wait_for(self, pattern: str, timeout_s: float, during=None) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            found = re.search(pattern, self.capture())
            if found:
                return found
            if during is not None:
                during()
            time.sleep(0.2)
        raise AssertionError(f"the pane never showed {pattern!r} within {timeout_s:.0f} s; it shows:\n"
                             + self.captures[-1][1])

    def hold(self, key: str, seconds: float) -> None:
        """A held key: its auto-repeat at ~30 Hz."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.keys(key)
            time.sleep(0.033)

    def close(self) -> None:
        socket = self.tmux("display-message", "-p", "#{socket_path}").strip()
        self.tmux("kill-server")
        if socket:
            Path(socket).unlink(missing_ok=True)  # the server may leave it behind


def numbers(pattern: str, captures) -> list[float]:
    return [float(m.group(1)) for _, text in captures for m in [re.search(pattern, text)] if m]


def lit_taxels(text: str) -> int:
    """Shaded cells in the taxel map (the line labelled ``taxels`` and the three below it)."""
    lines = text.splitlines()
    row = next((i for i, line in enumerate(lines) if "│ taxels" in line), None)
    if row is None:
        return 0
    return sum(sum(line[18:30].count(c) for c in "░▒▓█") for line in lines[row:row + 4]) // 2


def bag_series(bag: Path):
    """topic -> (stamps s, messages) in stamp order, read with rosbags: not the code that wrote the bag."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        wanted = [c for c in reader.connections
                  if c.topic in ("/leader/ee_pose", "/follower/ee_pose", "/follower/contact_wrench")]
        for connection, t_ns, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, connection.msgtype)
            # The header stamp (when it was published), not the receive time: a stalled recorder delays that.
            out.setdefault(connection.topic, []).append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, msg))
    return {topic: (np.array([t for t, _ in rows]), [m for _, m in rows])
            for topic, rows in ((topic, sorted(rows, key=lambda row: row[0])) for topic, rows in out.items())}


def position_at(series, t: float, window_s: float = 0.3) -> np.ndarray:
    """The median position over the ``window_s`` before ``t`` (s), or the last one before it (a stalled arm)."""
    times, msgs = series
    chosen = [m.pose.position for tm, m in zip(times, msgs) if t - window_s <= tm <= t]
    if not chosen:
        chosen = [msgs[max(0, int(np.searchsorted(times, t)) - 1)].pose.position]
    return np.median([[p.x, p.y, p.z] for p in chosen], axis=0)


@pytest.mark.skipif(TMUX is None, reason="tmux is not installed (scripts/setup.sh installs it)")
def keyboard_launch(bag: Path, status: Path, stty: Path, options: str = "") -> str:
    """The shell command of the pane: the launch, then its exit code and the terminal's modes kept."""
    env = f"PYTHONPATH={os.pathsep.join([str(ROOT), os.environ.get('PYTHONPATH', '')])}"
    return (f"env -u COLUMNS -u LINES {env} {sys.executable} -m palpation_ros.cli.main launch teleop --operator keyboard "
            f"--duration 40 --bag {bag} --domain-id {DOMAIN_ID} --start-timeout {START_TIMEOUT_S:.0f} {options}; "
            f"echo $? > {status}; stty -a > {stty}; sleep 30")


def quit_and_wait(pane: Pane, stty: Path) -> str:
    """``q``, then the pane once the launch has ended (or after 60 s)."""
    pane.keys("q")
    deadline = time.monotonic() + 60
    while not stty.exists() and time.monotonic() < deadline:
        time.sleep(0.5)
    return pane.capture()


def test_a_person_drives_the_graph_through_tmux(tmp_path):
    bag, status, stty = tmp_path / "B", tmp_path / "status", tmp_path / "stty"
    pane = Pane(keyboard_launch(bag, status, stty), tmp_path)
    try:
        pane.wait_for(r"last key\s+ready", START_TIMEOUT_S)  # the leader's states arrive: the keys work
        marks = {"start": time.time()}
        pane.hold("f", 2.5)  # down 5 mm + 2.5 s at 20 mm/s: to the box's floor, 5 mm under the surface
        pane.wait_for(r"height\s+[-+]\d+\.\d mm touching", 20.0, during=lambda: pane.keys("f"))
        marks["touching"] = time.time()
        pane.keys(" ")  # press 3 N
        time.sleep(0.5)
        pane.keys("+")  # 3.5 N; each key within 1 s keeps the press
        # Pressing and settled: the last two frames show it in contact above 1 N (a key each 0.5 s keeps it).
        pressed = r"contact force\s.*?([1-7]\.\d+) N"
        pane.wait_for(pressed, 10.0, during=lambda: (time.sleep(0.3), pane.keys("x")))  # x: a key, no action
        pane.wait_for(pressed, 1.0)
        marks["stroke"] = time.time()
        taps = 8
        for _ in range(taps):  # a stroke along +y: eight taps of 5 mm, half a second apart
            pane.keys("a")
            pane.capture()
            time.sleep(0.5)
        # No key for 1 s: the press lets go by itself (a space now would start a new press).
        pane.wait_for(r"│ press\s+off", 10.0)
        time.sleep(0.5)
        marks["stroked"] = time.time()
        pane.hold("r", 1.0)  # lift: 5 mm and 1 s at 20 mm/s asked
        pane.wait_for(r"│ pad .*height\s+\+(1[0-9]|[2-9][0-9])\.\d mm", 15.0)  # the follower 10 mm up or more
        marks["lifted"] = time.time()
        pane.capture()
        final = quit_and_wait(pane, stty)
    finally:
        pane.close()
    logs = bag.with_name("B.logs")
    assert status.exists(), f"the launch did not end within 60 s of q; pane:\n{final}"
    assert status.read_text().strip() == "0", final
    assert re.search(r"(?<!-)icanon", stty.read_text()) and re.search(r"(?<!-)echo ", stty.read_text())  # restored
    launch_log = (logs / "launch.log").read_text()
    assert "SIGINT: stopping" in launch_log, launch_log  # q stopped it, not --duration
    assert "bag closed" in (logs / "recorder.log").read_text()

    pressing = [(t, text) for t, text in pane.captures if marks["touching"] < t < marks["stroked"]]
    forces = numbers(r"contact force\s.*?(\d+\.\d+) N", pressing)
    assert forces and max(forces) > 1.0, f"contact force on the screen during the press: {forces}; last:\n{final}"
    lit = [lit_taxels(text) for _, text in pressing]
    assert max(lit) >= 6, f"lit taxels on the screen during the press: {lit}"
    assert max(numbers(r"max (\d+\.\d+) N", pressing)) > 0.05
    rates = numbers(r"screen (\d+) Hz", pane.captures)
    assert np.median(rates) >= 10, f"screen refresh rates shown: {rates}"

    series = bag_series(bag)  # opens through the summary of a closed bag
    leader = series["/leader/ee_pose"]
    before, after = position_at(leader, marks["stroke"]), position_at(leader, marks["stroked"])
    asked = taps * CONFIG.coarse_step_m
    assert after[1] - before[1] == pytest.approx(asked, rel=0.2), (before, after)
    assert abs(after[0] - before[0]) < 0.2 * asked
    top = PHANTOM.top_z_m
    start, touching = position_at(leader, marks["start"]), position_at(leader, marks["touching"])
    assert start[2] - top == pytest.approx(0.04, abs=0.005) and touching[2] - top < 0.005  # went down to it
    assert position_at(leader, marks["lifted"])[2] - after[2] > 0.01  # and up again
    times, wrenches = series["/follower/contact_wrench"]
    force = np.array([np.linalg.norm([w.wrench.force.x, w.wrench.force.y, w.wrench.force.z]) for w in wrenches])
    during = (times > marks["stroke"]) & (times < marks["stroked"])
    assert force[during].max() > 1.0, "the follower never pressed on the phantom during the stroke"
    follower = series["/follower/ee_pose"]
    assert position_at(follower, marks["stroked"])[2] - top < 0.002  # on (in) the surface
    print(f"screen: contact up to {max(forces):.2f} N, up to {max(lit)} taxels lit, median {np.median(rates):.0f} Hz; "
          f"bag: stroke {1e3 * (after[1] - before[1]):.1f} mm along y of {1e3 * asked:.0f} mm asked "
          f"({1e3 * (after[0] - before[0]):+.1f} mm in x), follower pressing up to {force[during].max():.2f} N")


def test_the_force_guard_trips_and_shows_on_the_screen(tmp_path):
    """The follower's force guard lowered to a 1 N ceiling and a 2 N limit (15 N in config/teleop.yaml),
    so that the keyboard's 3 N press trips it: the screen says the follower aborted; h (home) lifts
    the hand, the follower follows again and the alert goes; the follower pressed little past the
    limit (read from the bag)."""
    import yaml

    from palpation_ros.config import DEFAULT_PARAMS_FILE, config_dir

    params = yaml.safe_load((config_dir() / DEFAULT_PARAMS_FILE).read_text())
    params["follower_arm"]["ros__parameters"].update(force_ceiling_n=1.0, force_limit_n=2.0)
    params_file = tmp_path / "guard.yaml"
    params_file.write_text(yaml.safe_dump(params))
    bag, status, stty = tmp_path / "B", tmp_path / "status", tmp_path / "stty"
    pane = Pane(keyboard_launch(bag, status, stty, f"--params-file {params_file}"), tmp_path)
    try:
        pane.wait_for(r"last key\s+ready", START_TIMEOUT_S)
        pane.hold("f", 2.5)  # down to the box's floor, 5 mm under the surface
        pane.keys(" ")  # and press 3 N (the descent alone may trip the 2 N limit already)
        aborted = pane.wait_for(r"ALERT.*teleop aborted: contact force (\d+\.\d+) N above the 2 N limit", 20.0,
                                during=lambda: (time.sleep(0.3), pane.keys("f")))  # keys keep the press on
        marks = {"aborted": time.time()}
        pane.keys("h")  # home: the hand goes up, past the 10 mm that re-engage the follower
        pane.wait_for(r"│ pad .*height\s+\+(2[0-9]|[3-9][0-9])\.\d mm", 20.0)
        marks["home"] = time.time()
        # The alert is gone once the follower's next report says it follows again: two frames in a row without it.
        deadline, shown = time.monotonic() + 10.0, [True]
        while time.monotonic() < deadline and any(shown[-2:]):
            time.sleep(0.2)
            cleared = pane.capture()
            shown.append("teleop aborted" in cleared)
        final = quit_and_wait(pane, stty)
    finally:
        pane.close()
    assert status.read_text().strip() == "0", final
    assert "teleop aborted" not in cleared, cleared
    follower_log = node_log(bag.with_name("B.logs"), "follower_arm").read_text()
    assert "teleop aborted: contact force" in follower_log and "following again" in follower_log, follower_log[-2000:]
    times, wrenches = bag_series(bag)["/follower/contact_wrench"]
    force = np.array([np.linalg.norm([w.wrench.force.x, w.wrench.force.y, w.wrench.force.z]) for w in wrenches])
    # Tripped at the limit; then the arm's momentum into the silicone carries on for some 30 ms (1.2 N
    # more in a quiet run, 2.1 N once in a full run, with the pad still descending as it pressed), and
    # the retreat takes the force under the limit: above it for a moment, where the press alone would
    # have held the pad there for seconds.
    above_s = float((force > 2.0).sum()) * float(np.median(np.diff(times)))
    print(f"tripped at {aborted.group(1)} N; the bag's largest force {force.max():.2f} N, above the limit {above_s:.3f} s")
    assert 2.0 <= float(aborted.group(1)) < 2.5, aborted.group(0)
    assert force.max() < 2.0 + 3.0 and above_s < 0.25, (force.max(), above_s)


def test_without_a_terminal_it_says_so_and_starts_nothing(tmp_path):
    bag = tmp_path / "B"
    result = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "launch", "teleop", "--operator",
                             "keyboard", "--duration", "5", "--bag", str(bag), "--domain-id", str(DOMAIN_ID)],
                            stdin=subprocess.PIPE, capture_output=True, text=True, timeout=60)
    assert result.returncode != 0
    assert "needs a terminal: standard input and output are not a TTY" in result.stderr, result.stderr
    assert not bag.exists() and not bag.with_name("B.logs").exists()  # before the graph: nothing started


def test_emulated_sites_without_a_terminal_say_so_and_make_no_network(tmp_path):
    from palpation_ros.sites.network import SiteNetwork, existing_namespaces

    result = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "launch", "teleop", "--operator",
                             "keyboard", "--emulated-sites", "--duration", "5", "--log-dir", str(tmp_path / "logs")],
                            stdin=subprocess.PIPE, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "not a TTY" in result.stderr, result.stderr
    assert not (tmp_path / "logs").exists()
    assert not set(SiteNetwork().namespaces.values()) & existing_namespaces()


@pytest.mark.skipif(os.geteuid() != 0, reason="the emulated sites need root (network namespaces)")
def test_the_operator_at_the_console_site_of_emulated_sites(tmp_path):
    """The keyboard at the console site, the graph split over a 10 ms link: the screen shows the link's
    latency and the contact at the robot's follower; q ends both sites and the robot's bag closes."""
    bag, status, stty = tmp_path / "B", tmp_path / "status", tmp_path / "stty"
    pane = Pane(keyboard_launch(bag, status, stty, "--emulated-sites --link-delay 10"), tmp_path)
    try:
        pane.wait_for(r"last key\s+ready", START_TIMEOUT_S)
        link = pane.wait_for(r"link (\d+\.\d) ms", 30.0)
        pane.hold("f", 2.5)
        pane.wait_for(r"height\s+[-+]\d+\.\d mm touching", 20.0, during=lambda: pane.keys("f"))
        final = quit_and_wait(pane, stty)
    finally:
        pane.close()
    assert status.exists() and status.read_text().strip() == "0", final
    assert re.search(r"(?<!-)icanon", stty.read_text())  # the terminal restored
    assert 8.0 < float(link.group(1)) < 60.0, link.group(0)  # 10 ms asked, one way, on a loaded machine
    logs = bag.with_name("B.logs")
    sites_log = (logs / "sites.log").read_text()
    assert "[robot]" in sites_log  # the robot's lines went there while the operator had the terminal
    # q is Ctrl-C to the terminal's foreground group, this command included (or the console's end is seen first).
    assert re.search(r"SIGINT: stopping both sites|the console site stopped \(exit code 0\)", sites_log + final)
    assert "link console to robot" in final  # the terminal given back: the summary is shown there
    assert "bag closed" in (logs / "robot" / "recorder.log").read_text()
    times, wrenches = bag_series(bag)["/follower/contact_wrench"]
    force = np.array([np.linalg.norm([w.wrench.force.x, w.wrench.force.y, w.wrench.force.z]) for w in wrenches])
    assert force.max() > 0.05, "the follower at the robot site never touched the phantom"


def test_the_screen_draws_the_stiffness_map_small_with_the_pad_on_it():
    """The map node's grid (ny, nx; P 0-1, NaN off the top) shrunk to characters: the stiff patch red
    where it is (+y up), the pad's mark over its cell, the top's outline blank outside."""
    cells = np.full((40, 60), 0.1)           # 2 mm cells: 120 x 80 mm, origin (-60, -40) mm
    cells[28:32, 40:46] = 0.99               # an inclusion at x +22..+32 mm, y +16..+24 mm
    cells[:, :3] = np.nan                    # off the top along -x
    model = ScreenModel(Phantom.load("silicone_block"), 8.0)
    model.follower_m = model.phantom.to_world(np.array([[0.0, 0.0, 0.05]]))[0]
    model.stiffness_map(cells, (-0.06, -0.04), 0.002, inclusions=1)
    small = model.state.stiffness_map
    rows, columns = small.probability.shape
    assert columns <= 28 and rows <= 8
    red = np.argwhere(small.probability >= 0.5)
    assert len(red) and (red[:, 0] < rows / 2).all() and (red[:, 1] > columns / 2).all()   # upper right
    assert small.pad_cell == (rows - 1 - rows // 2, columns // 2)
    text = screen_text(ScreenState(stiffness_map=small))
    map_rows = [line for line in text.splitlines() if "█" in line or "▒" in line or "◆" in line]
    assert len(map_rows) == rows and "◆" in text and "1 inclusion(s) found" in text
    assert all(line.split("│")[1][16] == " " for line in map_rows)   # the column off the top is blank
