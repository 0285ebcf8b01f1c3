"""viewer: the running graph in the browser, through Rerun (``palpation view``, ``palpation launch ... --view``).

Starts Rerun's web viewer and gRPC server (``palpation_ros/view/server.py``) on ``bind`` (127.0.0.1),
page on ``port``, gRPC on ``port + 1``, and logs the URL to open; with ``save`` it also writes the
recording to that .rrd file. Reads the arms' joint states, both forces, the taxels, the phantom's
cloud and /diagnostics (``palpation_ros/view/feed.py``).

One more subscriber that does not slow the graph down: every reader is best effort, keep last 1, and
the loop takes what waits on them ``rate_hz`` times a second, so the graph's 500 Hz streams cost it
``rate_hz`` messages a second each, not 500 (DDS overwrites the rest in its C++ reader history).
"""
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import Image, JointState, PointCloud2
from visualization_msgs.msg import MarkerArray

from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.process_exit import exit_without_teardown
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.ros.diagnostics import Diagnostics
from palpation_ros.ros.loop import FixedRateLoop
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import LATCHED_QOS, STATE_QOS
from palpation_ros.view.server import ViewerServer
from palpation_ros.view.session import View

MESSAGE_TYPES = {"/leader/joint_states": JointState, "/follower/joint_states": JointState,
                 "/follower/contact_wrench": WrenchStamped, "/leader/feedback_wrench": WrenchStamped,
                 "/tactile/image": Image, "/phantom/points": PointCloud2, "/diagnostics": DiagnosticArray,
                 "/stiffness_map/probability": OccupancyGrid, "/stiffness_map/inclusions": MarkerArray}
MAP_TOPICS = ("/stiffness_map/probability", "/stiffness_map/inclusions")   # latched, as the map node offers them


class ViewerNode(PalpationNode):
    def __init__(self):
        super().__init__("viewer")
        phantom = Phantom.load(declare(self, "phantom", "silicone_block", "phantom name in config/phantoms/ "
                                       "(its inclusions are drawn with the cloud)"))
        model = PandaModel(ConfigParameters(self, PandaConfig).config)
        rate_hz = declare(self, "rate_hz", 30.0, "how often the newest messages are taken and shown (Hz)", 1.0, 200.0)
        bind = declare(self, "bind", "127.0.0.1", "address the viewer's ports listen on (0.0.0.0: every interface)")
        port = declare(self, "port", 9090, "web page port; the gRPC server takes port + 1", 1, 65534)
        save = declare(self, "save", "", "also write the recording to this .rrd file ('' = no file)")
        meshes = declare(self, "meshes", "collision", "the arms drawn with their 'collision' meshes (light, for a browser "
                         "that draws in software) or their detailed 'visual' ones")
        self.server = ViewerServer(bind, port)
        self.view = View(model, phantom, server=self.server, save=save or None, pose_rate_hz=rate_hz,
                         plot_rate_hz=rate_hz, meshes=meshes)
        self.get_logger().info(f"open {self.server.url}" + (f"; saving to {save}" if save else ""))
        self.rejected = 0
        subscriptions = [self.create_subscription(
            kind, topic, lambda msg, topic=topic: self.receive(topic, msg),
            LATCHED_QOS if topic in ("/phantom/points", *MAP_TOPICS) else 10 if topic == "/diagnostics" else STATE_QOS)
            for topic, kind in MESSAGE_TYPES.items()]
        # The loop only paces the takes: each message is shown by its subscription's callback.
        self.loop = FixedRateLoop(self, rate_hz, lambda: None, poll=subscriptions)
        self.diagnostics = Diagnostics(self, [], self.loop)
        self.diagnostics.extra = lambda: [(f"shown {topic}", str(n)) for topic, n in self.view.feed.shown.items()] + [
            ("rejected_messages", str(self.rejected))]

    def receive(self, topic: str, msg) -> None:
        try:
            self.view.feed.handle(topic, msg, self.get_clock().now().nanoseconds / 1e9)
        except ValueError as err:
            self.rejected += 1
            self.get_logger().warn(f"ignored {topic}: {err}", throttle_duration_sec=1.0)

    def close(self) -> None:
        if not self.view.close():
            self.get_logger().warn("the rerun server did not take the last of the recording within 1 s")
        self.server.close()


def main(args=None):
    main_for(ViewerNode, args)
    # Asked to stop while starting: end without Python's teardown, whose rerun exit hook would wait,
    # without a limit, for the server to take everything logged so far.
    exit_without_teardown()


if __name__ == "__main__":
    main()
