"""The ``palpation`` command: one argparse entry point, one module per subcommand.

Each name in ``SUBCOMMANDS`` is a module ``palpation_ros.cli.<name>`` that exposes

- ``HELP: str``, the one-line summary shown by ``palpation --help``;
- ``add_arguments(parser)``, which fills its ``argparse`` subparser;
- ``run(args) -> int``, the exit status;
- optionally ``EXIT_WITHOUT_TEARDOWN = True``: the process ends right after ``run()`` returns, without
  Python's module teardown (``palpation_ros.process_exit.exit_without_teardown``).

Subcommand modules are imported to build the parser, so they must keep heavy imports (torch,
pybullet, open3d, pinocchio) inside ``run()``: that keeps ``palpation --help`` fast. A name listed
here whose module is missing, or lacks one of the three attributes, is a programming error and
fails loudly rather than being skipped.

Errors: a ``ValueError`` or ``FileNotFoundError`` raised by ``run()`` is a user error (bad phantom
name, missing params file, a file that does not parse: ``palpation_ros.config.FileFormatError``,
``<path>:<line>:<column>: cannot parse YAML: ...``) and prints ``palpation <cmd>: error: <message>``
to stderr with exit status 2; ``--debug`` shows the traceback instead.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType

from palpation_ros import __version__

PROG = "palpation"
SUBCOMMANDS: tuple[str, ...] = ("sim", "snapshot", "bench", "bag", "launch", "run", "heart", "explore", "demos", "train", "evaluate",
                                "examine", "sites", "plot", "view", "replay", "phantoms")
REQUIRED_ATTRIBUTES = ("HELP", "add_arguments", "run")
USER_ERRORS = (ValueError, FileNotFoundError)


def load_subcommand(name: str) -> ModuleType:
    """Import ``palpation_ros.cli.<name>`` and check it has the subcommand interface."""
    module_name = f"{__package__ or 'palpation_ros.cli'}.{name}"
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name != module_name:
            raise  # the module exists but one of its own imports is missing
        raise RuntimeError(
            f"subcommand '{name}' is listed in palpation_ros.cli.main.SUBCOMMANDS "
            f"but module {module_name} does not exist"
        ) from err
    missing = [attr for attr in REQUIRED_ATTRIBUTES if not hasattr(module, attr)]
    if missing:
        raise RuntimeError(
            f"subcommand module {module_name} lacks {', '.join(missing)} "
            f"(each needs HELP: str, add_arguments(parser) and run(args) -> int)"
        )
    return module


def build_parser(names: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The full parser; ``names`` defaults to ``SUBCOMMANDS`` (looked up at call time)."""
    names = SUBCOMMANDS if names is None else names
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Robotic palpation on simulated Franka Panda arms (palpation_ros).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback when a command fails"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in names:
        module = load_subcommand(name)
        help_text = str(module.HELP)
        cmd = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(cmd)
        cmd.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    module: ModuleType = args._module
    try:
        status = module.run(args)
    except USER_ERRORS as err:
        if args.debug:
            raise
        print(f"{PROG} {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG} {args.command}: interrupted", file=sys.stderr)
        return 130
    status = int(status or 0)
    if getattr(module, "EXIT_WITHOUT_TEARDOWN", False):
        from palpation_ros.process_exit import exit_without_teardown

        exit_without_teardown(status)
    return status


if __name__ == "__main__":
    sys.exit(main())
