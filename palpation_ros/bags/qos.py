"""Offered QoS profiles in rosbag2's (Jazzy, metadata version 9) YAML form.

rosbag2_storage/src/rosbag2_storage/qos.cpp encodes each profile as a map with ``history``, ``depth``,
``reliability``, ``durability``, ``deadline``, ``lifespan``, ``liveliness``,
``liveliness_lease_duration`` and ``avoid_ros_namespace_conventions``; from version 9 the policies
are the rmw strings (``keep_last``, ``best_effort``, ``transient_local``, ``automatic``...) and the
times ``{sec, nsec}`` maps. The MCAP channel metadata key ``offered_qos_profiles`` holds the YAML dump
of the list (``serialize_rclcpp_qos_vector``, default version 9); metadata.yaml v9 holds the same
list as a YAML sequence rather than a string.

Profiles here are plain dicts, so this module needs no rclpy; :func:`profile_to_dict` reads any
object shaped like ``rclpy.qos.QoSProfile`` (duck typing).
"""
from __future__ import annotations

from typing import Any

import yaml

NS_PER_S = 1_000_000_000
# RMW_DURATION_INFINITE = INT64_MAX ns, encoded by rosbag2 as {sec: 9223372036, nsec: 854775807}.
DURATION_INFINITE_NS = 2**63 - 1
FIELDS = ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
          "liveliness_lease_duration", "avoid_ros_namespace_conventions")
TIME_FIELDS = ("deadline", "lifespan", "liveliness_lease_duration")
# rosbag2 v8 and earlier wrote the rmw enum values as integers.
_V8_ENUMS = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"},
    "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"},
}


def time_dict(ns: int) -> dict[str, int]:
    ns = int(ns)
    return {"sec": ns // NS_PER_S, "nsec": ns % NS_PER_S}


def time_ns(value: dict[str, int]) -> int:
    return int(value["sec"]) * NS_PER_S + int(value["nsec"])


def make_profile(history: str = "keep_last", depth: int = 10, reliability: str = "reliable",
                 durability: str = "volatile", deadline_ns: int = 0, lifespan_ns: int = 0,
                 liveliness: str = "system_default", liveliness_lease_duration_ns: int = 0,
                 avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    return {
        "history": history, "depth": int(depth), "reliability": reliability, "durability": durability,
        "deadline": time_dict(deadline_ns), "lifespan": time_dict(lifespan_ns), "liveliness": liveliness,
        "liveliness_lease_duration": time_dict(liveliness_lease_duration_ns),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def _duration_ns(value: Any) -> int:
    return int(getattr(value, "nanoseconds", value))


def profile_to_dict(profile: Any) -> dict[str, Any]:
    """A QoSProfile-like object (rclpy) → rosbag2 v9 profile dict."""
    return make_profile(
        history=profile.history.name.lower(), depth=profile.depth,
        reliability=profile.reliability.name.lower(), durability=profile.durability.name.lower(),
        deadline_ns=_duration_ns(profile.deadline), lifespan_ns=_duration_ns(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=_duration_ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def _dump_profile(profile: dict[str, Any]) -> list[str]:
    lines = []
    for key in FIELDS:
        value = profile[key]
        if key in TIME_FIELDS:
            lines.append(f"{key}:")
            lines.append(f"  sec: {int(value['sec'])}")
            lines.append(f"  nsec: {int(value['nsec'])}")
        elif isinstance(value, bool):
            lines.append(f"{key}: {'true' if value else 'false'}")
        else:
            lines.append(f"{key}: {value}")
    return lines


def dump_profiles(profiles: list[dict[str, Any]]) -> str:
    """The string rosbag2 stores in MCAP channel metadata (yaml-cpp block style, no trailing newline)."""
    if not profiles:
        return "[]"
    out = []
    for profile in profiles:
        lines = _dump_profile(profile)
        out.append("- " + lines[0])
        out.extend("  " + line for line in lines[1:])
    return "\n".join(out)


def _normalize(item: dict[str, Any]) -> dict[str, Any]:
    profile = dict(item)
    for key, names in _V8_ENUMS.items():
        value = profile.get(key, "unknown")
        if isinstance(value, int):
            profile[key] = names.get(value, "unknown")
        else:
            profile[key] = str(value).lower()
    profile["depth"] = int(profile.get("depth", 0))
    for key in TIME_FIELDS:
        profile[key] = time_dict(time_ns(profile.get(key, {"sec": 0, "nsec": 0})))
    profile["avoid_ros_namespace_conventions"] = bool(profile.get("avoid_ros_namespace_conventions", False))
    return profile


def parse_profiles(value: str | list | None) -> list[dict[str, Any]]:
    """Channel-metadata string or metadata.yaml sequence (v4–v9) → list of v9 profile dicts."""
    if not value:
        return []
    items = yaml.safe_load(value) if isinstance(value, str) else value
    if not items:
        return []
    if not isinstance(items, list):
        raise ValueError(f"offered_qos_profiles is not a list of profiles: {value!r}")
    return [_normalize(item) for item in items]
