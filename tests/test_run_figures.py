"""The figures `bench link` reads from a robot site's bag, on /diagnostics built as the nodes send them."""
from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from palpation_ros.sites.run_figures import follower_drop_rate

RATE_HZ = 500.0


def _report(t_s: float, node: str, key: str, value: int) -> DiagnosticArray:
    array = DiagnosticArray()
    array.header.stamp = Time(sec=int(t_s), nanosec=int(round((t_s % 1) * 1e9)))
    array.status = [DiagnosticStatus(name=node, values=[KeyValue(key=key, value=str(value))])]
    return array


def test_the_follower_drop_rate_compares_only_where_the_leader_count_is_known():
    """The leader publishes 500 Hz from 0 to 10 s and reports its count each second from 0.7 s to
    9.7 s; the follower gets every state 50 ms later and reports each second from −3 to 12 s, before
    the leader's first report and after its last. Nothing is lost, so the rate is 0; clamping the
    leader's count outside its reports made it −11 %, as `bench link` printed down to −0.06."""
    delay_s, lost = 0.05, 0.01
    published = lambda t: int(RATE_HZ * min(max(t, 0.0), 10.0))  # noqa: E731
    diagnostics = [_report(t + 0.7, "leader_arm", "published /leader/joint_states", published(t + 0.7))
                   for t in range(10)]
    for lost_share, expected in ((0.0, 0.0), (lost, lost)):
        follower = [_report(t, "follower_arm", "leader_joint_states received",
                            int((1 - lost_share) * published(t - delay_s))) for t in range(-3, 13)]
        rate = follower_drop_rate({"/diagnostics": diagnostics + follower}, after_s=0.0, delay_s=delay_s)
        assert abs(rate - expected) < 0.002, (lost_share, rate)
