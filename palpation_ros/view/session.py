"""One view: a Rerun recording streamed to the viewer's server and/or saved to an ``.rrd`` file,
with its scene and the feed that fills it (the live node and ``palpation view --bag`` both open one)."""
from __future__ import annotations

from pathlib import Path

import rerun as rr

from palpation_ros.view.blueprint import blueprint
from palpation_ros.view.feed import GraphFeed
from palpation_ros.view.scene import Scene

APPLICATION_ID = "palpation_ros"


class View:
    """``server``: a ViewerServer to stream to (None: none); ``save``: an .rrd path (None: none).
    ``model``: the PandaModel of both arms; ``phantom``: the Phantom whose inclusions are drawn;
    ``meshes``: the arms' "collision" meshes (light, for a browser that draws in software) or "visual"."""

    def __init__(self, model, phantom=None, server=None, save: str | Path | None = None,
                 pose_rate_hz: float = 30.0, plot_rate_hz: float = 100.0, meshes: str = "collision"):
        if server is None and not save:
            raise ValueError("a view needs somewhere to go: a server to stream to or a file to save")
        self.recording = rr.RecordingStream(APPLICATION_ID)
        sinks = []
        if server is not None:
            sinks.append(rr.GrpcSink(server.grpc_url))
        if save:
            Path(save).parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(save)))
        self.recording.set_sinks(*sinks, default_blueprint=blueprint())
        scene = Scene(self.recording, model.urdf, finger_opening_m=model.config.finger_opening_m, meshes=meshes)
        self.feed = GraphFeed(scene, model, phantom, pose_rate_hz=pose_rate_hz, plot_rate_hz=plot_rate_hz)

    def close(self, timeout_s: float = 1.0) -> bool:
        """Send what is buffered, for ``timeout_s`` at most, and close the sinks (the .rrd file is
        complete after this). False if it could not all be sent in time: the sinks are then left as
        they are, since rerun's ``disconnect`` waits for a stalled server without a limit, and a node
        must stop within the launcher's 5 s (it ends with ``os._exit``, which waits for nothing)."""
        try:
            self.recording.flush(timeout_sec=timeout_s)
        except RuntimeError:  # rerun: "Flush timed out - not all log messages were sent"
            return False
        self.recording.disconnect()
        return True
