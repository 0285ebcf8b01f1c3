"""Parameters: the ROS 2 params files in ``config/`` feed both the rclpy nodes and the in-process rig.

A params file maps node names to ``ros__parameters``; the ``/**`` section applies to every node.
Each library component has a frozen dataclass of its parameters, built here from one node's section,
so a value set in ``config/teleop.yaml`` means the same thing in ``palpation sim`` and in the graph.

Every YAML file a user hands in (params, phantoms, a bag's metadata.yaml) is read by ``load_yaml``: one
that does not parse raises a ``FileFormatError`` naming the file, the line and the column.
"""
from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")

DEFAULT_PARAMS_FILE = "teleop.yaml"


def config_dir() -> Path:
    """The directory holding params files and phantom definitions.

    Looked up in order: ``$PALPATION_CONFIG_DIR``, the source tree (editable installs and tests),
    ``<prefix>/share/palpation_ros/config`` (pip wheels), the package's ament share directory
    (colcon installs).
    """
    candidates = []
    if os.environ.get("PALPATION_CONFIG_DIR"):
        candidates.append(Path(os.environ["PALPATION_CONFIG_DIR"]))
    candidates.append(Path(__file__).resolve().parents[1] / "config")
    candidates.append(Path(sys.prefix) / "share" / "palpation_ros" / "config")
    for candidate in candidates:
        if (candidate / DEFAULT_PARAMS_FILE).is_file():
            return candidate
    try:  # a colcon install: share/ sits beside lib/ of the package's own prefix
        from ament_index_python.packages import get_package_share_directory
        candidate = Path(get_package_share_directory("palpation_ros")) / "config"
        if (candidate / DEFAULT_PARAMS_FILE).is_file():
            return candidate
        candidates.append(candidate)
    except (ImportError, LookupError, OSError):  # not sourced into a ROS 2 environment
        pass
    raise FileNotFoundError(
        "palpation_ros config directory not found; looked in "
        + ", ".join(str(c) for c in candidates)
        + " (set PALPATION_CONFIG_DIR to the folder holding teleop.yaml)"
    )


PHANTOM_HEART_CSV = "heart/phantom_heart.csv"


def data_dir() -> Path:
    """The directory holding the shipped data (``heart/phantom_heart.csv``, see data/heart/README.md).

    Looked up as ``config_dir()`` is: the source tree, ``<prefix>/share/palpation_ros/data`` (pip
    wheels), the package's ament share directory (colcon installs).
    """
    candidates = [Path(__file__).resolve().parents[1] / "data",
                  Path(sys.prefix) / "share" / "palpation_ros" / "data"]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory("palpation_ros")) / "data")
    except (ImportError, LookupError, OSError):  # not sourced into a ROS 2 environment
        pass
    for candidate in candidates:
        if (candidate / PHANTOM_HEART_CSV).is_file():
            return candidate
    raise FileNotFoundError("palpation_ros data directory not found; looked in "
                            + ", ".join(str(c) for c in candidates))


class FileFormatError(ValueError):
    """A file a user gave (phantom, params, dataset) cannot be read or does not parse.

    The message starts with the file, and its line and column where the parser knows them
    (``path:line:column: cannot parse YAML: ...``), on one line, as the ``palpation`` command prints it.
    """


def load_yaml(path: str | Path) -> Any:
    """The content of the YAML file ``path``; a FileFormatError naming the file and the line if it does not parse."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise FileFormatError(f"{path}: not a UTF-8 text file (byte {err.start}: {err.reason})") from None
    except OSError as err:
        raise FileFormatError(f"{path}: cannot read it: {err.strerror}") from None
    try:
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        problem = err.problem or err.context or "malformed"
        started = err.context_mark
        if err.context and err.problem:  # e.g. "while parsing a flow sequence": where the unclosed part began
            problem += (f" ({err.context} at line {started.line + 1}, column {started.column + 1})"
                        if started and (started.line, started.column) != (mark.line, mark.column)
                        else f" ({err.context})")
        raise FileFormatError(f"{where}: cannot parse YAML: {problem}") from None
    except yaml.reader.ReaderError as err:  # a control character; its position counts characters of the text
        line = text.count("\n", 0, err.position) + 1
        column = err.position - (text.rfind("\n", 0, err.position) + 1) + 1
        character = f"#x{err.character:04x}" if isinstance(err.character, int) else repr(err.character)
        raise FileFormatError(f"{path}:{line}:{column}: cannot parse YAML: unacceptable character {character}: "
                              f"{err.reason}") from None


def require_zip_archive(path: Path, what: str) -> None:
    """A FileFormatError unless ``path`` starts as a zip archive does (NPZ datasets, torch model files)."""
    with path.open("rb") as f:
        magic = f.read(4)
    if magic != b"PK\x03\x04":
        raise FileFormatError(f"{path}: not {what} (its first bytes are {magic!r}, not a zip archive's)")


def read_params_file(path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """Read a ROS 2 params file into ``{node_name: {param: value}}`` (``/**`` kept as its own key)."""
    path = Path(path) if path is not None else config_dir() / DEFAULT_PARAMS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"params file not found: {path}")
    data = load_yaml(path) or {}
    if not isinstance(data, dict):
        raise FileFormatError(f"{path}: a params file maps node names to 'ros__parameters'")
    sections: dict[str, dict[str, Any]] = {}
    for node, body in data.items():
        node = str(node)
        if not isinstance(body, dict) or "ros__parameters" not in body:
            raise FileFormatError(f"{path}: section '{node}' has no 'ros__parameters'")
        params = body["ros__parameters"] or {}
        if not isinstance(params, dict):
            raise FileFormatError(f"{path}: '{node}.ros__parameters' maps parameter names to values, got {params!r}")
        sections[node.lstrip("/") if node != "/**" else node] = dict(params)
    return sections


def node_params(sections: dict[str, dict[str, Any]], node: str) -> dict[str, Any]:
    """The parameters one node sees: the ``/**`` section overlaid with the node's own section."""
    merged = dict(sections.get("/**", {}))
    merged.update(sections.get(node, {}))
    return merged


def load_section(cls: type[T], path: str | Path, section: str, overrides: dict[str, Any]) -> T:
    """The dataclass ``cls`` from one node section of a params file (over its ``/**`` section), with
    the ``overrides`` that are not None (a command line's flags) on top."""
    params = node_params(read_params_file(path), section)
    params.update({k: v for k, v in overrides.items() if v is not None})
    return from_params(cls, params, f"{section} parameters")


def param(default: T, description: str) -> T:
    """A field of a config dataclass: its default, and its description (what it sets, with its unit), which
    is what a node declares the field's ROS parameter with (``ros/params.ConfigParameters``)."""
    return dataclasses.field(default=default, metadata={"description": description})


def description(field: dataclasses.Field) -> str:
    """The description a field was given with ``param``; empty for a field without one."""
    return field.metadata.get("description", "")


def from_params(cls: type[T], params: dict[str, Any], where: str) -> T:
    """Build the dataclass ``cls`` from the entries of ``params`` that name its fields.

    Entries for other components are ignored (a node section also holds shared values), lists become
    tuples so the result stays hashable and frozen, and a missing field keeps its default.
    """
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items() if k in names}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: {err}") from err


def check_positive(where: str, **values: float) -> None:
    """Raise a ValueError naming every value that is not a finite positive number."""
    bad = [k for k, v in values.items() if not (isinstance(v, (int, float)) and 0 < v < float("inf"))]
    if bad:
        raise ValueError(f"{where}: {', '.join(bad)} must be finite and > 0 (got "
                         + ", ".join(f"{k}={values[k]!r}" for k in bad) + ")")


def check_length(where: str, name: str, value: tuple, length: int) -> None:
    if len(value) != length:
        raise ValueError(f"{where}: {name} needs {length} values, got {len(value)}")
