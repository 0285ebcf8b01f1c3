"""The layout the browser opens with: the 3D scene on the left; the taxels and the time plots on the
right. The 3D view's background is one solid colour (``BACKGROUND_RGB``), so a drawn arm is told from
an empty view by its pixels alone (tests/test_view.py)."""
from __future__ import annotations

import rerun.blueprint as rrb

BACKGROUND_RGB = (24, 28, 36)
# Looking at both arms from in front of the phantom, a little above (the leader stands at y = -0.8 m).
EYE_M = (2.0, 0.9, 1.2)
LOOK_AT_M = (0.25, -0.4, 0.3)


def blueprint() -> rrb.Blueprint:
    hidden = [f"- /{arm}/panda/collision_geometries/**" for arm in ("leader", "follower")]
    scene = rrb.Spatial3DView(
        name="arms, phantom and forces", origin="/",
        contents=["+ /**", "- /plots/**", "- /taxels/**", *hidden],
        background=rrb.Background(color=BACKGROUND_RGB),
        eye_controls=rrb.EyeControls3D(position=EYE_M, look_target=LOOK_AT_M, eye_up=(0.0, 0.0, 1.0)))
    plots = rrb.Vertical(
        rrb.Spatial2DView(name="taxels: normal force", origin="/taxels"),
        rrb.TimeSeriesView(name="contact and feedback force (N)", origin="/plots/forces"),
        rrb.TimeSeriesView(name="tracking error (mm)", origin="/plots/tracking"),
        rrb.TimeSeriesView(name="leader → follower latency (ms)", origin="/plots/latency"))
    return rrb.Blueprint(rrb.Horizontal(scene, plots, column_shares=[3, 2]),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed"))
