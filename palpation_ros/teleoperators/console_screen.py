"""The keyboard operator's screen: what a haptic device would make the hand feel, drawn in characters.

``ScreenState`` is everything the screen shows, built each frame by ``ScreenModel`` from what the
node reads off the graph's topics and from the keyboard hand; ``render(state)`` is a pure function
from it to a rich renderable (no terminal needed: tests render it to text). One screen, redrawn in place by ``rich.live.Live``:

- the pad over the phantom: x, y (phantom frame, mm) and its height above the surface under it;
- the contact force (the phantom on the follower's pad) as a bar, the press ceiling marked;
- the wall's feedback force on the leader as a bar, with its direction;
- the 4 × 6 taxel map: each taxel's normal force as a shade (`` ░▒▓█``, also coloured);
- the live stiffness map (nodes/stiffness_map.py) of the top, small: P(inclusion) per character
  cell, blue to red, ``◆`` where the pad is, and the inclusions found so far;
- the tracking error leader → follower, the recording's state and duration, the link latency when
  the sites are split, the follower's alerts (hold, force ceiling, abort) and what the last key did.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from rich.bar import Bar
from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from palpation_ros.teleoperators.keyboard import KEYS

SHADES = " ░▒▓█"
BAR_WIDTH = 28  # the screen fits 80 columns
CONTACT_FULL_SCALE_N = 10.0
FEEDBACK_FULL_SCALE_N = 10.0
TAXEL_FULL_SCALE_N = 0.5     # a taxel this loaded is drawn full
TAXEL_LIT_N = 0.02           # below this a taxel is drawn blank (the skin's noise is 0.004 N)
MAP_COLUMNS = BAR_WIDTH      # the small map: at most this many characters across the top's x ...
MAP_ROWS = 8                 # ... and rows along its y (a terminal's cell is about twice as tall as wide)


@dataclasses.dataclass(frozen=True)
class SmallMap:
    """The stiffness map shrunk to characters: (rows, columns) P(inclusion) (NaN off the top, each
    cell the largest of the map's cells in it), the pad's (row, column) or None, inclusions found."""

    probability: np.ndarray
    pad_cell: tuple[int, int] | None
    inclusions: int


def shrink_map(cells: np.ndarray, origin_m: tuple[float, float], resolution_m: float, pad_xy_m=None,
               inclusions: int = 0) -> SmallMap:
    """(ny, nx) P(inclusion) 0-1 (NaN off the top; an OccupancyGrid's rows are y) in the phantom frame
    with cell (0, 0)'s corner at ``origin_m`` -> a ``SmallMap`` of at most MAP_ROWS × MAP_COLUMNS, y up."""
    cells = np.asarray(cells, float)
    ny, nx = cells.shape
    columns = min(MAP_COLUMNS, nx)
    rows = min(MAP_ROWS, ny, max(1, round(columns * ny / nx / 2)))
    row_of, column_of = np.arange(ny) * rows // ny, np.arange(nx) * columns // nx
    small = np.full((rows, columns), np.nan)
    for r in range(rows):
        for c in range(columns):
            block = cells[np.ix_(row_of == r, column_of == c)]
            if np.isfinite(block).any():
                small[r, c] = np.nanmax(block)
    pad = None
    if pad_xy_m is not None:
        i = int((pad_xy_m[0] - origin_m[0]) / resolution_m)
        j = int((pad_xy_m[1] - origin_m[1]) / resolution_m)
        if 0 <= i < nx and 0 <= j < ny:
            pad = (rows - 1 - int(row_of[j]), int(column_of[i]))
    return SmallMap(small[::-1], pad, inclusions)   # row 0 at the top of the screen: +y up


def map_text(small: SmallMap | None) -> Text:
    text = Text()
    if small is None:
        return text.append("(no stiffness map: palpation launch ... --map)", style="dim")
    for r, row in enumerate(small.probability):
        for c, p in enumerate(row):
            if small.pad_cell == (r, c):
                text.append("◆", style="bold white on grey11")
            elif np.isnan(p):
                text.append(" ")
            else:
                red = int(255 * min(1.0, max(p, 0.0)))
                text.append("█" if p >= 0.5 else "▒", style=f"rgb({red},{60 + red // 3},{255 - red})")
        if r < len(small.probability) - 1:
            text.append("\n")
    return text


@dataclasses.dataclass
class Recording:
    paused: bool
    recorded_s: float          # time spent recording (not paused), s
    messages: int              # messages written to the bag
    stopped: str = ""          # why the recorder stopped writing ("disk full"...); "" while it writes


@dataclasses.dataclass
class ScreenState:
    """What the screen shows; None = not known (yet)."""

    connected: bool = False                         # leader states are arriving
    pad_xy_mm: tuple[float, float] | None = None    # the follower's pad, phantom frame
    height_mm: float | None = None                  # pad above the surface under it (< 0: indenting)
    target_mm: tuple[float, float, float] | None = None  # the hand target: x, y phantom frame, height over the top
    contact_force_n: float | None = None            # |F| of the phantom on the follower's pad
    feedback_force_n: np.ndarray | None = None      # the wall's force on the leader (world, N)
    taxels_n: np.ndarray | None = None              # rows × cols normal forces
    tracking_error_mm: float | None = None          # leader pad → follower pad
    recording: Recording | None = None              # None: no recorder in the graph
    link_latency_ms: float | None = None            # None: one site, no link
    alerts: tuple[str, ...] = ()                    # follower or recorder warnings now
    pressing: bool = False
    press_force_n: float = 0.0
    press_ceiling_n: float = 8.0
    fine: bool = False
    step_mm: float = 5.0
    speed_mm_per_s: float = 20.0
    message: str = ""
    screen_hz: float | None = None
    stiffness_map: SmallMap | None = None           # None: no stiffness_map node in the graph


def _number(value: float | None, fmt: str, unit: str) -> str:
    return "—" if value is None else f"{value:{fmt}} {unit}"


def force_bar(value_n: float | None, full_scale_n: float, color: str) -> Bar:
    return Bar(full_scale_n, 0.0, 0.0 if value_n is None else min(value_n, full_scale_n), width=BAR_WIDTH, color=color)


def direction(force_n: np.ndarray) -> str:
    """The force's dominant world direction as an arrow and axis, e.g. ``↑ +z``."""
    arrows = {(0, 1): "→ +x", (0, -1): "← -x", (1, 1): "↗ +y", (1, -1): "↙ -y", (2, 1): "↑ +z", (2, -1): "↓ -z"}
    axis = int(np.argmax(np.abs(force_n)))
    return arrows[(axis, 1 if force_n[axis] >= 0 else -1)]


def taxel_map(taxels_n: np.ndarray | None) -> Text:
    """The taxels' normal forces as rows of two-character shaded cells (blank below ``TAXEL_LIT_N``)."""
    text = Text()
    if taxels_n is None:
        return text.append("(no skin data yet)", style="dim")
    for r, row in enumerate(np.asarray(taxels_n, float)):
        for value in row:
            level = 0 if value < TAXEL_LIT_N else 1 + min(3, int(4 * value / TAXEL_FULL_SCALE_N))
            red = int(255 * min(1.0, max(value, 0.0) / TAXEL_FULL_SCALE_N))
            text.append(SHADES[level] * 2, style=f"rgb({red},{64 + red // 2},{255 - red}) on grey11")
        if r < len(taxels_n) - 1:
            text.append("\n")
    return text


def render(state: ScreenState) -> Panel:
    grid = Table.grid(padding=(0, 2))
    grid.add_column(style="bold", no_wrap=True, width=14)
    grid.add_column(no_wrap=True, width=BAR_WIDTH + 2)    # fixed widths: the screen does not jitter
    grid.add_column(no_wrap=True, width=26)
    xy = "—" if state.pad_xy_mm is None else f"x {state.pad_xy_mm[0]:+6.1f} mm  y {state.pad_xy_mm[1]:+6.1f} mm"
    height = _number(state.height_mm, "+6.1f", "mm")
    touching = state.contact_force_n is not None and state.contact_force_n > 0.05
    grid.add_row("pad", xy, f"height {height}" + (" touching" if touching else ""))
    target = "—" if state.target_mm is None else "x {:+6.1f} mm  y {:+6.1f} mm".format(*state.target_mm)
    grid.add_row("hand target", target, "" if state.target_mm is None else f"height {state.target_mm[2]:+6.1f} mm")
    grid.add_row("contact force", force_bar(state.contact_force_n, CONTACT_FULL_SCALE_N, "red"),
                 f"{_number(state.contact_force_n, '5.2f', 'N')}  ceiling {state.press_ceiling_n:g} N")
    feedback = state.feedback_force_n
    magnitude = None if feedback is None else float(np.linalg.norm(feedback))
    grid.add_row("wall feedback", force_bar(magnitude, FEEDBACK_FULL_SCALE_N, "cyan"),
                 _number(magnitude, "5.2f", "N") + ("" if not magnitude else f"  {direction(feedback)}"))
    peak = None if state.taxels_n is None else float(np.max(state.taxels_n))
    grid.add_row("taxels", taxel_map(state.taxels_n), f"max {_number(peak, '4.2f', 'N')}")
    found = state.stiffness_map
    grid.add_row("stiffness map", map_text(found), "" if found is None else
                 f"{found.inclusions} inclusion(s) found\nred: P(inclusion) high")
    grid.add_row("tracking error", _number(state.tracking_error_mm, "5.2f", "mm"), "leader → follower")
    grid.add_row("press", f"{'ON ' if state.pressing else 'off'} {state.press_force_n:.1f} N (+/-)",
                 f"{'fine' if state.fine else 'coarse'} {state.step_mm:g} mm, {state.speed_mm_per_s:g} mm/s held")
    if state.recording is None:
        recording = Text("not recording (no --bag)", style="dim")
    elif state.recording.stopped:  # the alert below says why, with the bag and the free space
        rec = state.recording
        recording = Text(f"STOPPED: {rec.stopped}, {rec.recorded_s:.1f} s", style="bold white on red")
    else:
        rec = state.recording
        recording = Text(f"{'PAUSED' if rec.paused else 'REC ●'} {rec.recorded_s:6.1f} s, {rec.messages} msgs",
                         style="yellow" if rec.paused else "red")
    link = "one site" if state.link_latency_ms is None else f"{state.link_latency_ms:.1f} ms"
    grid.add_row("recording", recording, f"link {link}")
    last = state.message if state.connected else "waiting for the leader arm (the graph is starting)"
    lines = [Text.assemble((f"{'last key':<16}", "bold"), last)]
    lines += [Text.assemble(("ALERT", "bold white on red"), " " * 11, (alert, "bold red")) for alert in state.alerts]
    hz = "" if state.screen_hz is None else f"  ·  screen {state.screen_hz:.0f} Hz"
    return Panel(Group(grid, *lines, Text(KEYS, style="dim")),
                 title="palpation teleop · keyboard operator", subtitle=f"what the hand would feel{hz}",
                 expand=False)


# The link latency shown when the sites are split: the site link's one-way time (half its measured
# round trip, ms) in /diagnostics (nodes/site_link.py). Any node reporting a value of this name is shown.
LINK_LATENCY_KEY = "one_way_ms"
ALERT_AGE_S = 3.0                     # a status older than this no longer raises an alert
WARN_LEVEL = 1


class GraphStatus:
    """What the graph's /diagnostics say that the operator must see: the recorder's state (paused,
    stopped by a failed write, messages written; the time spent recording is counted here), warnings
    of the follower and errors of any node, and the link latency (``LINK_LATENCY_KEY``: the two-site link's).

    The node hands each DiagnosticStatus over as plain values (``status``); the screen reads
    ``recording``, ``alerts`` and ``link_latency_ms``."""

    def __init__(self, watched_for_warnings: tuple[str, ...] = ("follower_arm", "recorder", "console_link")):
        self.watched = watched_for_warnings
        self.latest: dict[str, tuple[float, int, str]] = {}   # node -> (received s, level, message)
        self.paused: bool | None = None                      # None: no recorder heard from
        self.stopped = ""                                    # the recorder's reason it stopped writing
        self.messages = 0
        self.recorded_s = 0.0
        self._counted_to_s: float | None = None
        self.link_latency_ms: float | None = None

    def status(self, name: str, level: int, message: str, values: dict[str, str], now_s: float) -> None:
        self.latest[name] = (now_s, level, message)
        if LINK_LATENCY_KEY in values:
            try:
                self.link_latency_ms = float(values[LINK_LATENCY_KEY])
            except ValueError:
                pass
        if name == "recorder":
            self.tick(now_s)
            self.paused = values.get("paused") == "true"
            self.stopped = values.get("stopped", "")
            self.messages = sum(int(v) for k, v in values.items() if k.endswith(" written") and v.isdigit())

    def tick(self, now_s: float) -> None:
        """Count the time since the last call as recorded unless the recorder is paused."""
        if self.paused is False and not self.stopped and self._counted_to_s is not None:
            self.recorded_s += max(0.0, now_s - self._counted_to_s)
        self._counted_to_s = now_s

    def recording(self, now_s: float) -> Recording | None:
        self.tick(now_s)
        return None if self.paused is None else Recording(self.paused, self.recorded_s, self.messages, self.stopped)

    def alerts(self, now_s: float) -> tuple[str, ...]:
        out = []
        for name, (received_s, level, message) in sorted(self.latest.items()):
            if now_s - received_s > ALERT_AGE_S:
                continue
            if level > WARN_LEVEL or (level == WARN_LEVEL and name in self.watched and message != "paused"):
                out.append(f"{name}: {message}")
        return tuple(out)


class ScreenModel:
    """Builds each frame's ``ScreenState`` from what the graph sent (plain numbers: the node reads the
    messages) and the keyboard hand, in the phantom's frame. Inputs keep their last value between
    frames; ``frame(now_s)`` also measures the refresh rate over the last 2 s."""

    def __init__(self, phantom, press_ceiling_n: float):
        self.phantom, self.ceiling_n = phantom, press_ceiling_n
        self.top_m = phantom.top_z_m - phantom.position_m[2]   # the top surface, phantom frame
        self.state = ScreenState(press_ceiling_n=press_ceiling_n)
        self.graph = GraphStatus()
        self.leader_m: np.ndarray | None = None
        self.follower_m: np.ndarray | None = None
        self.path_status: dict = {}                            # the follower's replay state, latched
        self._frames: list[float] = []

    def follower_pose(self, position_m: np.ndarray) -> None:
        self.follower_m = np.asarray(position_m, float)
        local = self.phantom.to_phantom(self.follower_m[None])[0]
        self.state.pad_xy_mm = tuple(1e3 * local[:2])
        surface = self.phantom.surface_height_world(self.follower_m[None, :2])[0]
        self.state.height_mm = None if np.isnan(surface) else 1e3 * (self.follower_m[2] - surface)

    def contact(self, force_n: np.ndarray) -> None:
        self.state.contact_force_n = float(np.linalg.norm(force_n))

    def feedback(self, force_n: np.ndarray) -> None:
        self.state.feedback_force_n = np.asarray(force_n, float)

    def stiffness_map(self, cells: np.ndarray, origin_m: tuple[float, float], resolution_m: float,
                      inclusions: int) -> None:
        """The map node's OccupancyGrid as (ny, nx) P 0-1 (NaN off the top), drawn small under the pad."""
        pad = None if self.follower_m is None else self.phantom.to_phantom(self.follower_m[None])[0, :2]
        self.state.stiffness_map = shrink_map(cells, origin_m, resolution_m, pad, inclusions)

    def taxels(self, readings: np.ndarray) -> None:
        """rows × cols × [normal, shear_x, shear_y] (N): the normal channel is drawn."""
        self.state.taxels_n = np.asarray(readings, float)[..., 0]

    def frame(self, now_s: float, hand) -> ScreenState:
        """The state to draw now, with the keyboard hand's (``KeyboardHand``) target and press."""
        s = self.state
        s.connected = self.leader_m is not None
        if self.leader_m is not None and self.follower_m is not None:
            s.tracking_error_mm = 1e3 * float(np.linalg.norm(self.leader_m - self.follower_m))
        alerts = list(self.graph.alerts(now_s))
        if self.path_status.get("state") == "aborted":
            alerts.append(f"follower_arm aborted its path: {self.path_status.get('reason', '')}")
        if s.contact_force_n is not None and s.contact_force_n > self.ceiling_n:
            alerts.append(f"contact force above the press ceiling ({self.ceiling_n:g} N)")
        s.alerts = tuple(alerts)
        target = self.phantom.to_phantom(hand.position[None])[0] - [0.0, 0.0, self.top_m]
        s.target_mm = tuple(1e3 * target)
        s.pressing, s.press_force_n, s.fine, s.message = hand.pressing, hand.press_force_n, hand.fine, hand.message
        s.step_mm, s.speed_mm_per_s = 1e3 * hand.step_m, 1e3 * hand.speed_m_per_s
        s.recording, s.link_latency_ms = self.graph.recording(now_s), self.graph.link_latency_ms
        self._frames = [t for t in self._frames if now_s - t < 2.0] + [now_s]
        span = self._frames[-1] - self._frames[0]
        s.screen_hz = (len(self._frames) - 1) / span if len(self._frames) > 2 and span > 0 else None
        return s
