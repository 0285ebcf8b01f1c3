"""A scenario split over two hosts: which nodes one site runs, and what it must see of the other's.

Every node of a scenario belongs to a site (``NodeSpec.site``): the console (the hand, the leader,
the wall, the heart predictor) or the robot (the follower, the skin, the heart source, the path
generator, the explorer). A site starts its own nodes in the scenario's order; before each one it
waits for the topics the other site's earlier nodes publish, so the start order holds across the
link (the console's leader starts only once the robot's follower ticks). Once its nodes run it waits
for every topic of the other site. Discovery reaches only the named peer (``site_env``).
"""
from __future__ import annotations

import ipaddress
from dataclasses import dataclass, replace

from palpation_ros.graph.scenarios import SITES, NodeSpec

SITE_FASTDDS_PROFILE = "fastdds_site.xml"  # in config/


@dataclass(frozen=True)
class PeerTopics:
    """Topics the other site's nodes publish (a publisher must be seen) and those whose first
    message must have arrived (``flows``)."""
    published: tuple[str, ...] = ()
    flows: tuple[str, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.published or self.flows)


@dataclass(frozen=True)
class SitePlan:
    site: str
    peer: str  # the other site's address
    nodes: tuple[NodeSpec, ...]  # this site's, in start order
    before: dict[str, PeerTopics]  # node name -> what of the peer must be seen before it starts
    peer_topics: PeerTopics  # everything the peer publishes: seen before the run counts as started

    @property
    def other(self) -> str:
        return next(s for s in SITES if s != self.site)


def check_site(site: str) -> str:
    if site not in SITES:
        raise ValueError(f"unknown site '{site}'; choose one of {', '.join(SITES)}")
    return site


def check_peer(peer: str) -> str:
    """``peer`` as an IP address (what ROS_STATIC_PEERS takes here), or a ValueError naming it."""
    try:
        return str(ipaddress.ip_address(peer))
    except ValueError:
        raise ValueError(f"--peer must be the other site's IP address, not '{peer}'") from None


def _split_params(spec: NodeSpec) -> NodeSpec:
    """The node (or each node of a process) with its parameters for a split run."""
    if spec.parts:
        return replace(spec, parts=tuple(_split_params(part) for part in spec.parts))
    return spec.with_params(**spec.split_params) if spec.split_params else spec


def split(specs: list[NodeSpec], site: str, peer: str) -> SitePlan:
    """The plan of ``site`` for a scenario's configured node list ``specs``."""
    check_site(site)
    own, before = [], {}
    published, flows = [], []  # of the other site's nodes met so far
    for spec in specs:
        if spec.site == site:
            own.append(_split_params(spec))
            before[spec.name] = PeerTopics(tuple(published), tuple(flows))
        else:
            published += spec.publishes
            flows += spec.flows
    if not own:
        raise ValueError(f"no node of this scenario runs at the {site} site")
    return SitePlan(site, check_peer(peer), tuple(own), before, PeerTopics(tuple(published), tuple(flows)))


def site_env(env: dict[str, str], peer: str) -> dict[str, str]:
    """Discovery on this host and at the named peer only, by unicast: no multicast leaves the host.

    ``env`` is the graph's (``graph_env``). With the project's profile for this machine it becomes
    config/fastdds_site.xml (shared memory and 50 ms heartbeats, which let a reader across a lossy
    link ask for a lost sample in time: at 20 ms and 5 % loss, with Fast DDS's 3 s, the robot's bag
    lacked 45-48 % of the console's reliable wrenches; docs/sites.md), and in either case ROS 2's
    static peers (ROS_STATIC_PEERS) and the LOCALHOST range, where rmw_fastrtps adds its UDPv4
    transport (why not one bound to the link alone: the profile's comment).
    """
    from palpation_ros.config import config_dir
    from palpation_ros.graph.launcher import FASTDDS_PROFILE_VARIABLE, FASTDDS_PROFILES

    peer = check_peer(peer)
    out = dict(env, ROS_STATIC_PEERS=peer)
    if out.get(FASTDDS_PROFILE_VARIABLE) == str(config_dir() / FASTDDS_PROFILES[False]):
        out[FASTDDS_PROFILE_VARIABLE] = str(config_dir() / SITE_FASTDDS_PROFILE)
    out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return out
