"""``palpation view``: the graph in the browser, through Rerun's web viewer.

    palpation view [--port 9090] [--bind 127.0.0.1] [--save run.rrd] [--phantom NAME] [--domain-id N]
    palpation view --bag BAG [--save run.rrd] [--no-serve] [--port 9090] [--bind 127.0.0.1] [--phantom NAME]

Live: runs the ``viewer`` node in the foreground on the running graph's ROS_DOMAIN_ID and prints the
URL to open (``palpation launch <scenario> --view`` starts the same node with the graph). With
``--bag``: plays the bag into the same view, on the bag's own time, then serves it until Ctrl-C
(``--no-serve``: only write ``--save``). The page is on ``--port``, Rerun's gRPC server on the port
after it, both on 127.0.0.1 unless ``--bind`` says otherwise.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

HELP = "show the running graph (or a bag with --bag) in the browser: both arms, the phantom, forces, taxels, plots"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--bag", metavar="BAG", help="play this recorded bag instead of the running graph")
    parser.add_argument("--save", metavar="FILE.rrd", help="also write the recording to this file (Rerun .rrd)")
    parser.add_argument("--no-serve", action="store_true", help="with --bag and --save: write the file, serve nothing")
    parser.add_argument("--port", type=int, default=9090, help="web page port; Rerun's gRPC server takes the next one "
                                                               "(default 9090)")
    parser.add_argument("--bind", default="127.0.0.1",
                        help="address the ports listen on (default 127.0.0.1; 0.0.0.0 = every interface)")
    parser.add_argument("--phantom", help="phantom name in config/phantoms/ whose inclusions are drawn "
                                          "(default: config/teleop.yaml's)")
    parser.add_argument("--meshes", choices=("collision", "visual"), default="collision",
                        help="draw the arms with their collision meshes (default: light, for a browser that draws in "
                             "software) or their detailed visual ones")
    parser.add_argument("--params-file", metavar="FILE", help="ROS 2 params file of the robot and the phantom "
                                                              "(default: config/teleop.yaml)")
    parser.add_argument("--domain-id", type=int, metavar="N", help="live: ROS_DOMAIN_ID of the graph "
                                                                   "(default: $ROS_DOMAIN_ID or 0)")


def _params_file(path: str | None) -> Path:
    from palpation_ros.config import DEFAULT_PARAMS_FILE, config_dir

    params = Path(path) if path else config_dir() / DEFAULT_PARAMS_FILE
    if not params.is_file():
        raise FileNotFoundError(f"params file not found: {params}")
    return params.resolve()


def run(args) -> int:
    from palpation_ros.view.server import viewer_url

    if args.no_serve and not (args.bag and args.save):
        raise ValueError("--no-serve needs --bag and --save (otherwise nothing would be shown or written)")
    params_file = _params_file(args.params_file)
    if args.bag:
        return _play(args, params_file)
    from palpation_ros.graph.launcher import graph_env, ros_value
    from palpation_ros.graph.scenarios import viewer_spec

    env = graph_env(args.domain_id)
    spec = viewer_spec(port=args.port, bind=args.bind, save=args.save, phantom=args.phantom, meshes=args.meshes)
    argv = [sys.executable, "-m", spec.module, "--ros-args", "--params-file", str(params_file)]
    for name, value in spec.params.items():  # qualified: a params file's node section would win otherwise
        argv += ["-p", f"{spec.name}:{name}:={ros_value(value)}"]
    print(f"palpation view: ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}; open {viewer_url(args.bind, args.port)}", flush=True)
    sys.stderr.flush()
    os.execve(argv[0], argv, env)
    return 0  # not reached


def _robot_and_phantom(params_file: Path, phantom_name: str | None):
    """The arm model and the phantom the viewer node would use with this params file (``--phantom`` wins)."""
    from palpation_ros.config import node_params, read_params_file
    from palpation_ros.graph.scenarios import VIEWER
    from palpation_ros.phantoms.phantom import Phantom
    from palpation_ros.robots.panda_model import PandaConfig, PandaModel

    params = node_params(read_params_file(params_file), VIEWER)
    return PandaModel(PandaConfig.from_params(params)), Phantom.load(phantom_name or params.get("phantom", "silicone_block"))


def _play(args, params_file) -> int:
    from palpation_ros.view.bag import play_bag
    from palpation_ros.view.server import ViewerServer
    from palpation_ros.view.session import View

    bag = Path(args.bag)
    if not bag.exists():
        raise FileNotFoundError(f"bag {bag} does not exist")
    model, phantom = _robot_and_phantom(params_file, args.phantom)

    def stop(signum, frame):  # Ctrl-C, or SIGTERM, or SIGINT to a job started with `&` (which ignores it)
        raise KeyboardInterrupt

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, stop)
    server = None if args.no_serve else ViewerServer(args.bind, args.port)
    view = None
    try:
        view = View(model, phantom, server=server, save=args.save, meshes=args.meshes)
        if server is not None:
            print(f"open {server.url}", flush=True)
        start = time.monotonic()
        read = play_bag(bag, view.feed)
        shown = view.feed.shown
        # Everything sent and written now (Rerun's server keeps it for the browser).
        closed, view = view.close(timeout_s=120.0), None
        if not closed:
            raise RuntimeError("the recording could not be sent and written within 120 s")
        print(f"played {sum(read.values())} messages of {bag} in {time.monotonic() - start:.1f} s: "
              + ", ".join(f"{topic} {n} read, {shown[topic]} shown" for topic, n in read.items()), flush=True)
        if server is None:
            return 0
        print("serving the view until Ctrl-C", flush=True)
        while server.process.poll() is None:
            time.sleep(0.5)
        print(f"the rerun server exited with code {server.process.returncode}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        if view is not None:  # stopped while playing
            view.close()
        elif args.save:
            print(f"saved {args.save}", flush=True)
        if server is not None:
            server.close()
