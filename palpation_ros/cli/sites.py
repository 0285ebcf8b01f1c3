"""``palpation sites``: the console and robot sites as two hosts on this machine (``up|down|status|set|outage|link``).

``up`` makes the namespaces and starts the link emulator, detached: the network stays until ``down``.
A site's commands then run under ``ip netns exec <namespace>`` (``status`` prints the prefixes).
"""
from __future__ import annotations

import json
import shlex
import sys

HELP = "two sites (console, robot) on this machine, joined by an emulated link (up, down, status, set, outage, link)"


def loss_fraction(text: str) -> float:
    """``1%`` or ``0.01`` -> 0.01: a trailing % marks a percentage, a bare number is a fraction."""
    try:
        return float(text[:-1]) / 100.0 if text.endswith("%") else float(text)
    except ValueError:
        raise ValueError(f"--loss must be a fraction (0.01) or a percentage (1%), got {text!r}") from None


def add_link_settings(parser) -> None:
    parser.add_argument("--delay-ms", type=float, help="one-way delay, each direction, ms")
    parser.add_argument("--jitter-ms", type=float, help="jitter: delay varies uniformly by +- this, ms")
    parser.add_argument("--loss", type=loss_fraction, help="random loss: a fraction (0.01) or a percentage (1%%)")
    parser.add_argument("--rate-mbit", type=float, help="rate limit, Mbit/s (0 = unlimited)")


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="sites_command", metavar="SITES_COMMAND", required=True)
    up = sub.add_parser("up", help="make the site namespaces and the link; they stay until `down`")
    add_link_settings(up)
    up.add_argument("--subnet", default="10.213.0.0/24", help="private IPv4 subnet of the sites (default %(default)s)")
    up.add_argument("--seed", type=int, default=0, help="seed of the link's loss and jitter (default %(default)s)")
    sub.add_parser("down", help="stop the link and remove the namespaces (also a stale set from a killed run)")
    status = sub.add_parser("status", help="addresses, namespaces, link settings and counters")
    status.add_argument("--json", action="store_true", help="print the state as one JSON object")
    add_link_settings(sub.add_parser("set", help="change link settings while it runs (unnamed ones keep their values)"))
    outage = sub.add_parser("outage", help="take the link down for SECONDS, then back up")
    outage.add_argument("seconds", type=float)
    link = sub.add_parser("link", help="take the link down until `link up`, or bring it up")
    link.add_argument("state", choices=("up", "down"))
    for command in sub.choices.values():
        command.add_argument("--name", default="palpation",
                             help="the network's name: namespaces are NAME-console, NAME-robot, NAME-link")


def settings_given(args) -> dict:
    return {name: getattr(args, name) for name in ("delay_ms", "jitter_ms", "loss", "rate_mbit")
            if getattr(args, name) is not None}


def print_status(state: dict) -> None:
    settings = state["settings"]
    print(f"site network '{state['name']}': link {'up' if state['link_up'] else 'DOWN'}"
          + (f" (outage, {state['outage_left_s']:.1f} s left)" if state["outage_left_s"] else ""))
    print(f"  delay {settings['delay_ms']} ms +- {settings['jitter_ms']} ms, loss {settings['loss'] * 100:g} %, "
          f"rate {settings['rate_mbit'] or 'unlimited'} Mbit/s, seed {state['seed']}")
    for site, where in state["sites"].items():
        print(f"  {site:8s} {where['address']:15s} on {where['interface']}  run with: "
              f"ip netns exec {shlex.quote(where['namespace'])} COMMAND")
    for direction, counts in state["counters"].items():
        print(f"  {direction}: {counts['delivered_packets']} frames / {counts['delivered_bytes']} B delivered of "
              f"{counts['packets']}; lost {counts['lost_packets']}, while down {counts['down_packets']}, "
              f"overflow {counts['overflow_packets']}; queued {counts['queued']}")


def run(args) -> int:
    from palpation_ros.sites.network import SiteNetworkError

    try:
        return run_command(args)
    except SiteNetworkError as err:
        print(f"palpation sites: error: {err}", file=sys.stderr)
        return 1


def run_command(args) -> int:
    from palpation_ros.sites.link import LinkSettings
    from palpation_ros.sites.network import SiteNetwork, take_down

    if args.sites_command == "up":
        network = SiteNetwork(args.name, args.subnet, LinkSettings().changed(**settings_given(args)), args.seed,
                              detach=True).up()
        print_status(network.state())
        return 0
    if args.sites_command == "down":
        take_down(args.name)
        print(f"site network '{args.name}' is down")
        return 0
    network = SiteNetwork.attach(args.name)
    if args.sites_command == "set":
        if not settings_given(args):
            raise ValueError("sites set: name at least one of --delay-ms, --jitter-ms, --loss, --rate-mbit")
        network.set(**settings_given(args))
    elif args.sites_command == "outage":
        network.outage(args.seconds)
    elif args.sites_command == "link":
        network.set_link_up(args.state == "up")
    state = network.state()
    if getattr(args, "json", False):
        print(json.dumps(state))
    else:
        print_status(state)
    return 0
