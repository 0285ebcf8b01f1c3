"""Full ``ros2msg`` message definitions, as rosbag2 embeds them in MCAP schemas.

rosbag2 (``rosbag2_cpp/message_definitions/local_message_definition_source.cpp``, formerly
``rosbag2_storage_mcap/src/message_definition_cache.cpp``) writes the root type's ``.msg`` text, then
for every nested non-primitive type, once, depth first and in sorted order per message::

    <root .msg text>
    \\n================================================================================\\nMSG: pkg/Type\\n<its .msg text>

Field types are found with the same regular expression rosbag2 uses; a type without a package
(``Header`` inside ``std_msgs``) is qualified with the package of the message that names it. The
``MSG:`` line carries the name as written in the ``.msg`` (``std_msgs/Header``), as rosbag2 does.

``.msg`` files are looked up under ``<prefix>/share/<pkg>/msg/`` for each prefix of
``AMENT_PREFIX_PATH`` and then ``sys.prefix`` (where the ROS 2 PyPI wheels install them).
"""
from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

SEPARATOR = "=" * 80
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
})
# rosbag2's MSG_FIELD_TYPE_REGEX and PACKAGE_TYPENAME_REGEX.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
MAX_DEPTH = 50


class MessageDefinitionNotFound(FileNotFoundError):
    """No ``.msg`` file for a type on any search path."""


def search_prefixes() -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/msg/``: AMENT_PREFIX_PATH entries, then sys.prefix."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    seen: list[Path] = []
    for prefix in prefixes:
        if prefix not in seen:
            seen.append(prefix)
    return seen


def split_type_name(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → (``pkg``, ``Type``); ValueError for anything else."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise ValueError(f"message type name {type_name!r} is not of the form pkg/msg/Type")
    return match.group(1), match.group(2)


def normalize_type_name(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` → ``pkg/msg/Type``."""
    package, name = split_type_name(type_name)
    return f"{package}/msg/{name}"


def find_msg_file(type_name: str, prefixes: list[Path] | None = None) -> Path:
    package, name = split_type_name(type_name)
    tried = []
    for prefix in prefixes if prefixes is not None else search_prefixes():
        path = prefix / "share" / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path
        tried.append(str(path.parent))
    raise MessageDefinitionNotFound(
        f"no .msg definition for {type_name}: {name}.msg not found in {', '.join(tried) or 'no prefix'}"
        " (is the message package installed? set AMENT_PREFIX_PATH to its install prefix)"
    )


def parse_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types named in a ``.msg`` text, sorted (rosbag2 keeps them in a std::set)."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)


@lru_cache(maxsize=None)
def _msg_text(type_name: str, prefixes: tuple[Path, ...]) -> str:
    return find_msg_file(type_name, list(prefixes)).read_text(encoding="utf-8")


def message_definition(type_name: str, prefixes: list[Path] | None = None) -> str:
    """The full definition text rosbag2 writes as the ``ros2msg`` schema of ``type_name``."""
    prefix_key = tuple(prefixes if prefixes is not None else search_prefixes())
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f"reached maximum recursion depth resolving the definition of {type_name}")
        package, _ = split_type_name(name)
        text = _msg_text(normalize_type_name(name), prefix_key)
        result = text
        for dep in parse_dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                result += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(type_name, MAX_DEPTH)


def type_description_hash(type_name: str, prefixes: list[Path] | None = None) -> str:
    """The RIHS01 type hash from the ``.json`` type description beside the ``.msg`` ('' if absent)."""
    try:
        msg_file = find_msg_file(type_name, prefixes)
    except (MessageDefinitionNotFound, ValueError):
        return ""
    json_file = msg_file.with_suffix(".json")
    try:
        hashes = json.loads(json_file.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError):
        return ""
    wanted = normalize_type_name(type_name)
    for entry in hashes:
        if entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""
