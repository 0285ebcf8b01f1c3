"""The layers, by their imports (read from the source, every import statement, also those inside
functions): the library below, the one ROS layer (palpation_ros/ros) on it, the nodes on both.

- a node never imports another node; only the nodes' package (its ``__init__``: which nodes exist,
  and loading one by name; its ``__main__``: several in one process) loads them;
- the ROS layer loads no node by any means: no import of one, and no dynamic import (``importlib``,
  ``__import__``, ``runpy``) but of a ROS interface module (``<package>.msg``);
- nothing outside the ROS layer and the nodes imports rclpy or a ROS interface package (``*_msgs``,
  ``*_srvs``, ``*_interfaces``): the CLI's probes and benches use the ROS layer's tool nodes;
- the library (every palpation_ros package but ros/ and cli/) imports neither rclpy nor the ROS
  layer nor the nodes nor the CLI;
- the packages' imports form no cycle;
- private rclpy API appears only in the one allowed place, ``ros/loop.py``'s ``take_waiting``
  (tests/test_nodes.py fails if rclpy changes it): a name starting with ``_`` reached on an
  object, anything reached through an entity's C ``handle``, or an import of ``rclpy.impl``.
"""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHELLS = ("palpation_ros.ros", "palpation_ros.cli", "palpation_ros.nodes")
PRIVATE_RCLPY_ALLOWED = {"palpation_ros.ros.loop": ["handle.take_message"]}
NODE_TABLE = ("palpation_ros.nodes", "palpation_ros.nodes.__main__")  # the nodes' package, which loads them
DYNAMIC = "<dynamic>"  # a dynamic import of a name that is not a literal
ROS_INTERFACE_MODULES = ("*.msg", "*.srv", "*.action")  # what rosidl generates: a package's messages...
DYNAMIC_IMPORTERS = {"import_module", "__import__", "run_module", "run_path", "find_spec", "spec_from_file_location"}


def module_name(path: Path) -> str:
    relative = path.relative_to(ROOT).with_suffix("")
    parts = list(relative.parts)
    if parts[0] == "nodes":  # installed as palpation_ros.nodes (setup.py)
        parts.insert(0, "palpation_ros")
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def sources() -> dict[str, ast.Module]:
    files = sorted((ROOT / "palpation_ros").rglob("*.py")) + sorted((ROOT / "nodes").glob("*.py"))
    return {module_name(path): ast.parse(path.read_text(), str(path)) for path in files}


def dynamic_import(call: ast.Call) -> str | None:
    """The module a call of ``importlib.import_module``, ``__import__``, ``runpy.run_module``... loads: the
    literal name, an f-string with ``*`` for each value (``f"palpation_ros.nodes.{name}"``:
    ``palpation_ros.nodes.*``), or DYNAMIC; None if the call is no dynamic import."""
    function = call.func.attr if isinstance(call.func, ast.Attribute) else getattr(call.func, "id", None)
    if function not in DYNAMIC_IMPORTERS:
        return None
    argument = call.args[0] if call.args else None
    if isinstance(argument, ast.Constant) and isinstance(argument.value, str):
        return argument.value
    if isinstance(argument, ast.JoinedStr):
        return "".join(part.value if isinstance(part, ast.Constant) else "*" for part in argument.values)
    return DYNAMIC


def imports(tree: ast.Module) -> set[str]:
    """Every module the source imports: by statement, and by a dynamic import (``dynamic_import``)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and (name := dynamic_import(node)) is not None:
            found.add(name)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
    return found


def package(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "palpation_ros" and len(parts) > 1 else parts[0]


def is_ros_client(name: str) -> bool:
    """rclpy, or a package of ROS messages or services (rosidl's generated Python)."""
    top = name.split(".")[0]
    return top == "rclpy" or top.endswith(("_msgs", "_srvs", "_interfaces"))


def rclpy_users(modules: dict[str, ast.Module]) -> list[tuple[str, str]]:
    """(module, import) of every ROS client import outside the ROS layer and the nodes."""
    return [(module, name) for module, tree in modules.items()
            if not (within(module, "palpation_ros.ros") or within(module, "palpation_ros.nodes"))
            for name in imports(tree) if is_ros_client(name)]


def is_library(module: str) -> bool:
    return module.startswith("palpation_ros") and not module.startswith(SHELLS)


def within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def test_a_node_imports_no_other_node():
    found = [(module, name) for module, tree in sources().items()
             if within(module, "palpation_ros.nodes") and module not in NODE_TABLE
             for name in imports(tree) if within(name, "palpation_ros.nodes") and name != module]
    assert not found, found


def dynamic_names(tree: ast.Module) -> set[str]:
    """What the source's dynamic imports load (literal names, f-string prefixes with ``*``, or DYNAMIC)."""
    return {name for node in ast.walk(tree)
            if isinstance(node, ast.Call) and (name := dynamic_import(node)) is not None}


def node_loads(tree: ast.Module) -> list[str]:
    """What in a module of the ROS layer loads a node or may: a node's import, any dynamic import but of a
    ROS interface module (``message_class``'s ``f"{package}.msg"``)."""
    return sorted({name for name in imports(tree) if within(name, "palpation_ros.nodes")}
                  | {name for name in dynamic_names(tree) if not name.endswith(ROS_INTERFACE_MODULES)})


def test_the_ros_layer_loads_no_node():
    found = {module: loads for module, tree in sources().items()
             if within(module, "palpation_ros.ros") and (loads := node_loads(tree))}
    assert not found, found


def test_rclpy_only_in_the_ros_layer_and_the_nodes():
    found = rclpy_users(sources())
    assert not found, found


def test_the_library_imports_no_rclpy_ros_layer_node_or_cli():
    forbidden = ("rclpy", "palpation_ros.ros", "palpation_ros.nodes", "palpation_ros.cli")
    found = [(module, name) for module, tree in sources().items() if is_library(module)
             for name in imports(tree) if any(within(name, prefix) for prefix in forbidden)]
    assert not found, found


def test_the_packages_import_no_cycle():
    """Tarjan's strongly connected components over the package graph: each must be one package."""
    graph: dict[str, set[str]] = {}
    for module, tree in sources().items():
        graph.setdefault(package(module), set()).update(
            package(name) for name in imports(tree) if name.startswith("palpation_ros.") and package(name) != package(module))
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in graph.get(node, ()):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    assert not cycles, cycles


def private_rclpy_uses(tree: ast.Module) -> list[str]:
    """In a module that imports rclpy: ``x._name`` on anything but ``self`` (rclpy's objects, or ours
    holding them), and imports of rclpy's private modules (``rclpy.impl``, ``rclpy._rclpy…``)."""
    other_modules = {(alias.asname or alias.name).split(".")[0] for node in ast.walk(tree)
                     if isinstance(node, ast.Import) for alias in node.names if not within(alias.name, "rclpy")}
    attributes = {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)
                  and node.attr.startswith("_") and not node.attr.startswith("__")
                  and not (isinstance(node.value, ast.Name) and node.value.id in {"self"} | other_modules)}
    attributes |= {f"handle.{node.attr}" for node in ast.walk(tree) if isinstance(node, ast.Attribute)
                   and isinstance(node.value, ast.Attribute) and node.value.attr == "handle"}
    modules = {name for name in imports(tree) if within(name, "rclpy")
               and any(part.startswith("_") or part == "impl" for part in name.split(".")[1:])}
    return sorted(attributes | modules)


def test_private_rclpy_api_only_in_its_one_place():
    found = {module: uses for module, tree in sources().items()
             if any(within(name, "rclpy") for name in imports(tree)) and (uses := private_rclpy_uses(tree))}
    assert found == PRIVATE_RCLPY_ALLOWED


def test_the_checks_see_a_violation():
    """The walker itself: a node importing a node, the library importing rclpy, a cycle, a private call."""
    tree = ast.parse("import rclpy\nfrom palpation_ros.nodes import leader_arm\n"
                     "from rclpy.impl.implementation_singleton import rclpy_implementation\n"
                     "def f(sub):\n    from palpation_ros.ros.loop import FixedRateLoop\n    sub._callback_type\n"
                     "    self._mine\n    sub.handle.take_message(1, 2)\n    import os\n    os._exit(0)\n")
    assert {"rclpy", "palpation_ros.nodes.leader_arm", "palpation_ros.ros.loop.FixedRateLoop"} <= imports(tree)
    assert private_rclpy_uses(tree) == ["_callback_type", "handle.take_message", "rclpy.impl.implementation_singleton",
                                        "rclpy.impl.implementation_singleton.rclpy_implementation"]
    assert is_library("palpation_ros.heart.training") and not is_library("palpation_ros.ros.qos")
    probe = ast.parse("def probe():\n    import rclpy.executors\n    from std_srvs.srv import Trigger\n")
    found = rclpy_users({"palpation_ros.cli.launch": probe, "palpation_ros.ros.graph_probe": probe,
                         "palpation_ros.nodes.recorder": probe})
    assert sorted(found) == [("palpation_ros.cli.launch", name) for name in ("rclpy.executors", "std_srvs.srv",
                                                                              "std_srvs.srv.Trigger")]
    compose = ast.parse("import importlib\ndef node_class(name):\n"
                        "    return importlib.import_module(f'palpation_ros.nodes.{name}')\n"
                        "def other(name):\n    return __import__(name)\n")
    assert node_loads(compose) == [DYNAMIC, "palpation_ros.nodes.*"]
    assert node_loads(ast.parse("import importlib.util\nimportlib.util.find_spec('palpation_ros.nodes.x')\n"
                                "importlib.import_module(f'{package}.msg')\n")) == ["palpation_ros.nodes.x"]
    assert module_name(ROOT / "nodes" / "wall_model.py") == "palpation_ros.nodes.wall_model"
