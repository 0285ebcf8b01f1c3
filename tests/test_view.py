"""The browser view (``palpation view``) in a real browser, on a real teleop graph.

- ``palpation launch teleop --view`` runs the graph and the viewer node; headless Chromium (the Debian
  package ``chromium``, which scripts/setup.sh installs) opens the URL it prints and waits, in real
  time, until the 3D view draws the arms (pixels far from the view's solid background); then two
  screenshots a second apart must show them and their motion (they differ where the arms are);
  the viewer's ports listen on 127.0.0.1 only;
- ``palpation view --bag`` plays a teleop run's bag (the 20 s one of tests/conftest.py: the viewer
  node publishes nothing, so a run with ``--view`` records the same topics) into an .rrd file with
  every entity of the view;
- a joint state or taxel message the view cannot read is a ValueError naming what is wrong.
- the arms are drawn with their collision meshes by default, a tenth of the detailed scene or less.

The screenshots are kept in ``$PALPATION_VIEW_SHOTS`` when it is set (to look at them).
"""
from __future__ import annotations

import io
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from PIL import Image

from palpation_ros.view.blueprint import BACKGROUND_RGB
from palpation_ros.view.feed import arm_positions, taxel_normals
from palpation_ros.view.server import rerun_executable

from browser import Browser, chromium
from domains import domain_id

DOMAIN_ID = domain_id(__name__)
PORT = 19500 + 2 * DOMAIN_ID  # the page; Rerun's gRPC server takes the next port
WIDTH, HEIGHT = 800, 500  # small: SwiftShader draws every pixel on the CPU
SCENE_BOX = (8, 72, 470, 465)  # left, top, right, bottom: inside the 3D view of the blueprint's layout
FAR_FROM_BACKGROUND = 90  # colour distance (max over R, G, B) of an arm's pixel from the background
CHANGED = 40  # colour change of a pixel that moved between the two screenshots
DRAW_TIMEOUT_S = 150.0  # the first picture takes ~20 s on an idle machine, the arms' meshes more on a loaded one
MOTION_WINDOW_S = 90.0  # after the first picture: time for two screenshots in a row to show the arms moving (one took 31 s)
MOVED = 100  # pixels of the arms that must change between two screenshots a second apart


def palpation(*args: str) -> list[str]:
    return [sys.executable, "-m", "palpation_ros.cli.main", *args]


def scene(png: bytes) -> np.ndarray:
    """The 3D view's pixels (H, W, 3) of a screenshot."""
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB").crop(SCENE_BOX), dtype=int)


def background(pixels: np.ndarray) -> np.ndarray:
    """Pixels of the 3D view's solid background (the view is laid out; no loading or welcome screen)."""
    return (pixels == np.array(BACKGROUND_RGB)).all(axis=2)


def arms_drawn(png: bytes) -> bool:
    """The 3D view is up (a third of it background at least) and shows something on it (1 %)."""
    pixels = scene(png)
    return background(pixels).mean() > 0.3 and drawn(pixels).mean() > 0.01


def drawn(pixels: np.ndarray) -> np.ndarray:
    """Pixels far from the 3D view's solid background: the arms (and the phantom, the arrows)."""
    return np.abs(pixels - np.array(BACKGROUND_RGB)).max(axis=2) > FAR_FROM_BACKGROUND


class LiveRun:
    """``palpation launch teleop --view``: its output, as it comes, and the URL it printed."""

    def __init__(self):
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        self.process = subprocess.Popen(
            palpation("launch", "teleop", "--duration", "300", "--view", "--view-port", str(PORT),
                      "--domain-id", str(DOMAIN_ID)),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        self.lines: list[str] = []
        threading.Thread(target=lambda: self.lines.extend(self.process.stdout), daemon=True).start()

    def wait_for(self, pattern: str, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if (match := re.search(pattern, line)):
                    return match
            if self.process.poll() is not None:
                break
            time.sleep(0.2)
        raise AssertionError(f"no '{pattern}' in the launcher's output:\n" + "".join(self.lines[-30:]))

    def stop(self) -> int:
        """Ctrl-C, as a user stops a run: every node stops."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait()


@pytest.fixture
def live():
    run = LiveRun()
    try:
        # The viewer starts after every other node is up (the launcher allows them 90 s), then serves.
        run.url = run.wait_for(r"view: open (http://\S+)", 120).group(1)
        run.wait_for(r"topics have a publisher .* running", 120)
        yield run
    finally:
        run.code = run.stop()


def listening() -> set:
    """The addresses listening on the viewer's two ports."""
    return {c.laddr for c in psutil.net_connections(kind="tcp")
            if c.status == psutil.CONN_LISTEN and c.laddr.port in (PORT, PORT + 1)}


@pytest.mark.skipif(chromium() is None, reason="chromium is not installed (scripts/setup.sh installs it)")
def test_the_browser_draws_the_arms_moving(live):
    assert live.url.startswith(f"http://127.0.0.1:{PORT}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{PORT + 1}")
    deadline = time.monotonic() + 60.0  # the viewer node loads both arms' meshes, then starts the server
    while {address.port for address in listening()} != {PORT, PORT + 1} and time.monotonic() < deadline:
        time.sleep(0.5)
    listening_now = listening()
    assert {address.port for address in listening_now} == {PORT, PORT + 1}, (listening_now, "".join(live.lines[-20:]))
    assert {address.ip for address in listening_now} == {"127.0.0.1"}, f"the viewer listens beyond this machine: {listening_now}"

    shots = []  # (s since the browser opened, PNG)
    # At the default priority, in a session of its own, as a user's browser runs.
    with Browser(live.url, WIDTH, HEIGHT, nice=0) as browser:
        opened = time.monotonic()
        deadline = opened + DRAW_TIMEOUT_S
        while time.monotonic() < deadline:  # real-time waits: the web viewer loads, connects and draws on its own clock
            shots.append((time.monotonic() - opened, browser.screenshot()))
            if arms_drawn(shots[-1][1]):
                break
            time.sleep(2.0)
        # Then a screenshot a second for up to MOTION_WINDOW_S, until two drawn ones in a row show the
        # arms moved. A loaded machine's browser lags and redraws the whole view now and then (a frame
        # with no arm in between is no failure), and a steady press barely moves the arms for a second.
        drawn_at, drawn_in_time = shots[-1][0], arms_drawn(shots[-1][1])
        moved = 0
        while drawn_in_time and moved <= MOVED and time.monotonic() < opened + drawn_at + MOTION_WINDOW_S:
            time.sleep(1.0)
            shots.append((time.monotonic() - opened, browser.screenshot()))
            if arms_drawn(shots[-2][1]) and arms_drawn(shots[-1][1]):
                moved = moved_pixels(shots[-2][1], shots[-1][1])
    folder = os.environ.get("PALPATION_VIEW_SHOTS")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        for at_s, png in shots:
            (Path(folder) / f"view_{at_s:05.1f}s.png").write_bytes(png)
    drawn_shots = [at_s for at_s, png in shots if arms_drawn(png)]
    print(f"drawn after {drawn_at:.0f} s; {len(drawn_shots)} of {len(shots)} screenshots show the arms; "
          f"last motion {moved} pixels in 1 s")
    assert drawn_shots, f"the 3D view shows no arm after {drawn_at:.0f} s (screenshots in $PALPATION_VIEW_SHOTS)"
    assert moved > MOVED, (f"the arms did not move in {MOTION_WINDOW_S:.0f} s of screenshots a second apart "
                           f"(drawn at {[round(t) for t in drawn_shots]} s)")


def moved_pixels(first: bytes, second: bytes) -> int:
    """Pixels of the arms (drawn in either screenshot) whose colour changed between the two."""
    a, b = scene(first), scene(second)
    return int(((np.abs(a - b).max(axis=2) > CHANGED) & (drawn(a) | drawn(b))).sum())


def test_a_bag_plays_into_a_recording(teleop_launch, tmp_path):
    assert "bag closed" in teleop_launch.result.stdout, teleop_launch.result.stdout[-3000:]
    rrd = tmp_path / "teleop.rrd"
    played = subprocess.run(palpation("view", "--bag", str(teleop_launch.bag), "--save", str(rrd), "--no-serve"),
                            capture_output=True, text=True, timeout=300)
    assert played.returncode == 0, played.stdout + played.stderr
    assert "played" in played.stdout and rrd.is_file(), played.stdout
    printed = subprocess.run([str(rerun_executable()), "rrd", "print", str(rrd)], capture_output=True, text=True,
                             timeout=60).stdout
    rows: dict[str, int] = {}
    for count, entity in re.findall(r"with (\d+) rows \([^)]*\) - (\S+) ", printed):
        rows[entity] = rows.get(entity, 0) + int(count)
    wanted = [f"/{arm}/joints" for arm in ("leader", "follower")] + [
        "/world/phantom/cloud", "/world/phantom/inclusions", "/world/forces/contact", "/world/forces/feedback",
        "/taxels", "/plots/forces/contact", "/plots/forces/feedback", "/plots/tracking/error_mm",
        "/plots/latency/p50_ms", "/plots/latency/p99_ms"]
    missing = [entity for entity in wanted if entity not in rows]
    assert not missing, f"the recording lacks {missing}"
    # Each arm posed (seven joint rows a pose) at most 30 times a second of the bag: a few seconds' worth at least.
    assert min(rows[f"/{arm}/joints"] for arm in ("leader", "follower")) > 7 * 100, rows
    assert any(path.startswith("/follower/panda/visual_geometries/") for path in rows), "no arm mesh in the recording"


def test_bad_messages_are_named_not_shown():
    from types import SimpleNamespace as Msg

    with pytest.raises(ValueError, match="7 finite arm positions"):
        arm_positions(Msg(position=[0.0] * 6))
    with pytest.raises(ValueError, match="7 finite arm positions"):
        arm_positions(Msg(position=[0.0] * 6 + [float("nan")]))
    assert arm_positions(Msg(position=list(range(9)))).tolist() == list(range(7))  # the fingers after the arm
    dims = [Msg(size=4), Msg(size=6), Msg(size=3)]
    normals = taxel_normals(Msg(layout=Msg(dim=dims), data=np.arange(72.0)))
    assert normals.shape == (4, 6) and normals[0, 1] == 3.0  # channel 0 of row 0, column 1
    with pytest.raises(ValueError, match="taxels: layout"):
        taxel_normals(Msg(layout=Msg(dim=dims), data=np.arange(70.0)))
    from palpation_ros.sensors.taxels import image_fields  # the stamped form the skin publishes
    image = Msg(header=None, **image_fields(np.arange(24.0).reshape(4, 6)))
    assert taxel_normals(image)[1, 2] == 8.0
    with pytest.raises(ValueError, match="expected a 4 × 6 taxel image"):
        taxel_normals(Msg(header=None, **image_fields(np.zeros((3, 6)))))


def test_the_arms_are_drawn_with_their_light_meshes(tmp_path):
    """By default every link's mesh is its collision STL (a browser without a GPU draws each one in
    software, every frame); the scene's static part is then a small fraction of the detailed one's."""
    from palpation_ros.robots.panda_model import PandaModel, find_panda_urdf
    from palpation_ros.view.scene import light_urdf
    from palpation_ros.view.session import View

    files = re.findall(r'filename="package://\S+?/meshes/(\w+)/([\w-]+)\.(\w+)"', light_urdf(find_panda_urdf()))
    assert files and {(kind, ending) for kind, _, ending in files} == {("collision", "stl")}, files
    sizes = {}
    for meshes in ("collision", "visual"):
        saved = tmp_path / f"{meshes}.rrd"
        assert View(PandaModel(), save=saved, meshes=meshes).close(timeout_s=30.0)
        sizes[meshes] = saved.stat().st_size
    assert sizes["collision"] * 10 < sizes["visual"], sizes
    with pytest.raises(ValueError, match="meshes must be one of collision, visual"):
        View(PandaModel(), save=tmp_path / "x.rrd", meshes="detailed")
