"""publish a bag's messages with their timing

``crane-twin replay BAG [--rate R] [--start-offset S] [--loop] [--topic T ...]``
publishes every recorded message (as its recorded CDR bytes) on its topic at
the recorded pace, and ``/clock`` from the bag's time so that nodes run with
``use_sim_time:=true`` follow it. Exit codes: 0 played the whole bag, 1 played
what could be read of a truncated or corrupt bag (warning printed), 2 error,
128 + signal when stopped by SIGINT (130), SIGTERM (143) or SIGHUP (129); with
``--loop``, Ctrl-C is the normal end: 0.
"""
import signal
import sys

from crane_twin.cli.options import number
from crane_twin.report.exitcodes import FAILURE, PARTIAL, SUCCESS
from crane_twin.stop import first_signal


def add_arguments(parser):
    parser.add_argument("bag", help="bare .mcap file or rosbag2 directory")
    parser.add_argument("--rate", type=number("playback_rate"), default=1.0, help="playback speed factor (default 1.0)")
    parser.add_argument("--start-offset", type=number("start_offset"), default=0.0, metavar="S",
                        help="skip the first S seconds of the bag (default 0)")
    parser.add_argument("--loop", action="store_true", help="start over at the end, until interrupted")
    parser.add_argument("--topic", action="append", default=[], metavar="TOPIC",
                        help="replay only this topic (repeatable; default all but /clock)")
    parser.add_argument("--clock-hz", type=number("clock_hz"), default=100.0, metavar="HZ",
                        help="/clock rate in bag time (default 100; 0 = before every message)")
    parser.add_argument("--wait-for-subscribers", type=number("wait_s"), default=0.0, metavar="S",
                        help="wait up to S seconds for every topic to have a subscriber before playing")
    parser.add_argument("--view", action="store_true",
                        help="also serve the replay to Foxglove (WebSocket, ws://127.0.0.1:PORT), every "
                             "topic with the bag's own schemas, /tf included")
    parser.add_argument("--view-port", type=number("view_port"), default=8765, metavar="PORT",
                        help="TCP port of the --view server (default 8765)")


def run(args):
    from crane_twin.nodes.replay import ReplayOptions
    from crane_twin.nodes.replay import run as replay

    options = ReplayOptions(rate=args.rate, start_offset_s=args.start_offset, loop=args.loop,
                            clock_hz=args.clock_hz, topics=tuple(args.topic),
                            wait_for_subscribers_s=args.wait_for_subscribers)
    view_port = None
    if args.view:
        from crane_twin.view.server import check_port
        check_port("127.0.0.1", args.view_port)
        view_port = args.view_port
    node = replay(args.bag, options, view_port=view_port)
    if node is None:
        return FAILURE
    warnings = list(getattr(node.reader, "warnings", []) or [])
    for warning in warnings:
        print(f"crane-twin replay: warning: {warning}", file=sys.stderr)
    if node.unpublishable:
        print(f"crane-twin replay: note: not published on ROS (no Python interface installed): "
              f"{', '.join(f'{t} ({ty})' for t, ty in sorted(node.unpublishable.items()))}"
              f"{'; served to the viewer' if args.view else ''}", file=sys.stderr)
    # rclpy takes SIGINT and SIGTERM itself (shutting its context down); crane_twin.stop's
    # handlers, which rclpy calls on, recorded which one.
    received = first_signal() or signal.SIGINT
    print(f"replayed {node.published} messages on {len(node.topic_publishers)} topic(s) from {args.bag}"
          f"{f' (interrupted by {signal.Signals(received).name})' if node.interrupted else ''}; "
          f"mean lateness {node.mean_lateness_s * 1e3:.3f} ms")
    if node.interrupted and not (args.loop and received == signal.SIGINT):
        return 128 + received
    return PARTIAL if warnings else SUCCESS


def node_main(args=None):
    """``ros2 run crane_twin replay <bag> [--rate R] ...``: the same as ``crane-twin replay``.

    The node's console script lives here, above the nodes, so that the
    nodes layer never imports the CLI.
    """
    # Here, not at the top: the CLI starts without rclpy, and crane_twin.cli's
    # __init__ imports this module (one package, not a layer crossed).
    import rclpy.utilities

    from crane_twin.cli import main as cli_main

    argv = rclpy.utilities.remove_ros_args(list(sys.argv if args is None else ["replay", *args]))
    sys.exit(cli_main(["replay", *argv[1:]]))
