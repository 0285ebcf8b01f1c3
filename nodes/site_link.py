"""site_link: this site's view of the link to the other site (one per site when a scenario is split).

Pings the other site on /link/<site>/ping (sensor_msgs/TimeReference, stamped with the send time)
``ping_rate_hz`` (5) times a second and answers its pings on /link/<site>/pong (stamped with the answer
time, ``time_ref`` = the ping's stamp). From the answers it keeps the round trip and the other
site's clock offset (``sites/peer_clock.py``), and /diagnostics says whether the link is up, how
long and how often it was down, the round trip, the one-way delay and the offset (``unknown`` until
enough exchanges arrived); a change of the link's state is reported at once. Start it with the site's name and the peer's address.
"""
from sensor_msgs.msg import TimeReference
from std_msgs.msg import Header

from palpation_ros.graph.scenarios import SITES
from palpation_ros.ros.diagnostics import ERROR, OK, WARN, CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.messages import stamp_seconds, time_msg, time_seconds
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import STATE_QOS, STATE_READER_QOS
from palpation_ros.sites.peer_clock import PeerClock, PeerClockConfig


def ms(seconds) -> str:
    return "unknown" if seconds is None else f"{1e3 * seconds:.2f}"


class SiteLinkNode(PalpationNode):
    def __init__(self):
        super().__init__("site_link")
        self.site = declare(self, "site", "console", "this site: console or robot")
        if self.site not in SITES:
            raise ValueError(f"site_link: unknown site '{self.site}' (console or robot)")
        self.other = next(s for s in SITES if s != self.site)
        self.peer = declare(self, "peer", "", "the other site's address (for the reports)")
        rate_hz = declare(self, "ping_rate_hz", 5.0, "pings a second")
        self.clock = PeerClock(PeerClockConfig(down_after_s=declare(
            self, "down_after_s", 0.5, "nothing heard from the other site for this long: the link is down (s)")))
        self.pings = InputMonitor(f"{self.other}_ping", rate_hz)
        self.ping_out = CountingPublisher(self, TimeReference, f"/link/{self.site}/ping", STATE_QOS)
        self.pong_out = CountingPublisher(self, TimeReference, f"/link/{self.site}/pong", STATE_QOS)
        self.create_subscription(TimeReference, f"/link/{self.other}/ping", self.answer, STATE_READER_QOS)
        self.create_subscription(TimeReference, f"/link/{self.other}/pong", self.receive_pong, STATE_READER_QOS)
        self.create_timer(1.0 / rate_hz, self.ping)
        self.diagnostics = Diagnostics(self, [self.pings])
        self.diagnostics.level_check = self.level
        self.diagnostics.extra = self.report
        self.diagnostics.name = f"{self.site}_link"  # both sites' nodes are called site_link
        self.was_up = False

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def ping(self) -> None:
        now = self.now_s()
        self.clock.update(now)
        up = self.clock.is_up(now)
        if up != self.was_up:  # a change of the link's state is reported at once, not at the next second
            self.was_up = up
            self.diagnostics.publish()
        self.ping_out.publish(TimeReference(header=Header(stamp=time_msg(now), frame_id=self.site), source=self.site))

    def answer(self, msg: TimeReference) -> None:
        now = self.now_s()
        self.pings.received()
        self.clock.heard(now)
        self.pong_out.publish(TimeReference(header=Header(stamp=time_msg(now), frame_id=self.site), time_ref=msg.header.stamp,
                                            source=self.site))

    def receive_pong(self, msg: TimeReference) -> None:
        try:
            self.clock.exchange(time_seconds(msg.time_ref), stamp_seconds(msg.header), self.now_s())
        except ValueError as err:
            self.get_logger().warn(f"ignored pong: {err}", throttle_duration_sec=1.0)

    def level(self):
        now = self.now_s()
        where = f"link to the {self.other} site at {self.peer}"
        if not self.clock.is_up(now):
            silent = "never heard" if self.clock.last_heard_s is None else \
                f"nothing heard for {now - self.clock.last_heard_s:.1f} s"
            return ERROR, f"{where} down: {silent}"
        if not self.clock.offset_known:
            return WARN, f"{where} up; clock offset unknown yet"
        return OK, f"{where} up"

    def report(self):
        now = self.now_s()
        rtt = self.clock.round_trip_s()
        outages = self.clock.outages
        return [("site", self.site), ("peer", self.peer), ("link", "up" if self.clock.is_up(now) else "down"),
                ("round_trip_ms", ms(rtt)), ("one_way_ms", ms(None if rtt is None else rtt / 2)),
                ("clock_offset_ms", ms(self.clock.offset_s())), ("offset_known", str(self.clock.offset_known)),
                ("outages", str(len(outages))),
                ("last_outage_s", "none" if not outages else f"{outages[-1].duration_s(now):.2f}"),
                ("down_total_s", f"{sum(o.duration_s(now) for o in outages):.2f}")]


def main(args=None):
    main_for(SiteLinkNode, args)


if __name__ == "__main__":
    main()
