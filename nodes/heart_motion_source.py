"""heart_motion_source: the camera watching the beating heart; publishes the POI at the data's rate (25 Hz).

The data is a CSV (``t,x,y,z[,aux1_x,…]``), an MCAP bag (PointStamped topics) or a generator
(``synthetic``, ``realistic[:SEED]``), read by ``palpation_ros/heart/data.py``. Sample k is stamped with
its acquisition time on this machine's clock and published ``sensing_delay_s`` later
(``palpation_ros/heart/source.py``), so a subscriber measures the sensing delay from the stamps.

Topics (geometry_msgs/PointStamped, reliable keep-last 100, **mm** in the heart camera frame
``heart_camera``, as the data): ``/heart/poi``; with ``publish_aux`` and data that has auxiliary points,
``/heart/aux1`` … ``/heart/auxK``, one message per sample with the POI's stamp, published just before
it (the predictor joins them by stamp; ``heart.data.read_bag`` reads a recording of them back).
When the data ends (and ``loop`` is off) the node stops publishing, says so and keeps running.
"""
import time

from geometry_msgs.msg import PointStamped

from palpation_ros.heart.data import load
from palpation_ros.heart.source import SourceSchedule
from palpation_ros.ros.diagnostics import CountingPublisher, Diagnostics
from palpation_ros.ros.loop import FixedRateLoop
from palpation_ros.ros.messages import point_msg
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import SAMPLES_QOS

LOOP_RATE_HZ = 500.0  # publication times are kept to within one loop period (2 ms)


class HeartMotionSourceNode(PalpationNode):
    def __init__(self):
        super().__init__("heart_motion_source")
        data = declare(self, "data", "realistic", "CSV file, MCAP bag (file or directory), 'synthetic' or "
                                                  "'realistic[:SEED]'")
        bag_topic = declare(self, "bag_topic", "/heart/poi", "the POI's PointStamped topic when data is a bag")
        bag_aux = declare(self, "bag_aux_topics", [], "auxiliary points' PointStamped topics of a bag (same stamps; "
                                                      "empty = <bag_topic's namespace>/aux1, aux2, … as recorded)")
        rate_hz = declare(self, "rate_hz", 25.0, "sample rate of the generators (files keep their own times, Hz)",
                          1.0, 1000.0)
        duration_s = declare(self, "generator_duration_s", 60.0, "length of a generated series (s)", 1.0, 1e5)
        sensing_delay_s = declare(self, "sensing_delay_s", 0.02, "acquisition → publication delay (s)", 0.0, 1.0)
        publish_aux = declare(self, "publish_aux", True, "publish the auxiliary points on /heart/aux<k>")
        loop = declare(self, "loop", False, "start the data again when it ends")
        self.series = load(data, bag_topic, tuple(bag_aux) or None, duration_s=duration_s, rate_hz=rate_hz)
        self.schedule = SourceSchedule(self.series, sensing_delay_s, loop)
        self.poi_pub = CountingPublisher(self, PointStamped, "/heart/poi", SAMPLES_QOS)
        self.aux_pubs = [CountingPublisher(self, PointStamped, f"/heart/aux{k}", SAMPLES_QOS)
                         for k in range(1, self.series.n_aux + 1)] if publish_aux else []
        self.get_logger().info(f"{self.series.source}: {self.series.n} samples at {1 / self.series.dt_s:.1f} Hz, "
                               f"{self.series.n_aux} auxiliary point(s){'' if self.aux_pubs else ' (not published)'}, "
                               f"sensing delay {1e3 * sensing_delay_s:.0f} ms")
        # The data starts once the POI's subscribers have matched (the auxiliary points may have none).
        self.loop = FixedRateLoop(self, LOOP_RATE_HZ, self.tick, wait_for=[self.poi_pub])
        self.late_s_max = 0.0
        self.diagnostics = Diagnostics(self, loop=self.loop)
        self.diagnostics.extra = lambda: [
            ("data", self.series.source), ("samples_published", str(self.schedule.next)),
            ("samples_in_data", str(self.series.n)), ("done", str(self.schedule.done)),
            ("sensing_delay_ms", f"{1e3 * sensing_delay_s:.1f}"), ("publish_late_ms_max", f"{1e3 * self.late_s_max:.2f}")]

    def tick(self) -> None:
        now = time.time()
        if self.schedule.start_s is None:
            self.schedule.start(now)
        due = self.schedule.due(now)
        for stamp_s, k in due:
            self.late_s_max = max(self.late_s_max, now - stamp_s - self.schedule.sensing_delay_s)
            for j, pub in enumerate(self.aux_pubs):
                pub.publish(point_msg(stamp_s, self.series.aux_mm[k, 3 * j: 3 * j + 3]))
            self.poi_pub.publish(point_msg(stamp_s, self.series.poi_mm[k]))
        if due and self.schedule.done:
            self.get_logger().info(f"end of the data after {self.schedule.next} samples: no more POIs")


def main(args=None):
    main_for(HeartMotionSourceNode, args)


if __name__ == "__main__":
    main()
