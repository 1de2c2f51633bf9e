"""The ``crane-twin`` command: one subcommand per module in this package.

Each subcommand module defines ``add_arguments(parser)`` and ``run(args) -> int``
plus a module docstring whose first line is the subcommand's help. Modules are
imported only when their subcommand runs, so ``crane-twin cases`` never loads
rclpy and a missing optional dependency only affects its own subcommand.
"""
import argparse
import importlib
import sys

import crane_twin
from crane_twin import stop
from crane_twin.errors import CraneTwinError

# subcommand name -> (module, one-line help)
SUBCOMMANDS = {
    "cases": ("crane_twin.cli.cases", "list the paper's 24 load cases"),
    "simulate": ("crane_twin.cli.simulate", "simulate one case in-process (no ROS)"),
    "run": ("crane_twin.cli.run", "run a case through the ROS 2 nodes and record MCAP"),
    "analyze": ("crane_twin.cli.analyze", "comfort report of one or more bags"),
    "fatigue": ("crane_twin.cli.fatigue", "rainflow load spectra and damage-equivalent loads of a bag or simulate output"),
    "replay": ("crane_twin.cli.replay", "publish a bag's messages with their timing"),
    "study": ("crane_twin.cli.study", "run the paper's load-case study"),
    "urdf": ("crane_twin.cli.urdf", "write the crane's URDF for a load case"),
    "sweep": ("crane_twin.cli.sweep", "sweep parameters and cases in-process: results, plots, Pareto front"),
    "optimize": ("crane_twin.cli.optimize", "optimise parameters for comfort under constraints (Optuna)"),
}


class _Version(argparse.Action):
    """argparse's ``version`` action, with the version looked up only when asked for."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"crane_twin {crane_twin.__version__}")
        parser.exit()


def build_parser(argv):
    chosen = next((arg for arg in argv if not arg.startswith("-")), None)
    parser = argparse.ArgumentParser(
        prog="crane-twin",
        description="Forest crane digital twin and operator vibration comfort.",
    )
    parser.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub = subparsers.add_parser(name, help=help_text, description=help_text)
        # Import only the chosen subcommand's module: its arguments are needed
        # for parsing, the others' are not.
        if name == chosen:
            module = importlib.import_module(module_name)
            module.add_arguments(sub)
            sub.set_defaults(handler=module.run)
    return parser


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    # SIGINT, SIGTERM and SIGHUP end every command the same way (crane_twin.stop):
    # its own clean-up, one line on what it kept, nothing it started left running.
    stop.begin()
    try:
        with stop.StopSignals():
            return int(args.handler(args) or 0)
    except CraneTwinError as error:
        print(f"crane-twin {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as error:
        stop.end_started_processes()
        if not getattr(error, "reported", False):
            print(f"crane-twin {args.command}: interrupted ({stop.signal_label(error)}); nothing kept: "
                  f"files of earlier runs are unchanged", file=sys.stderr)
        return stop.exit_code(error)


if __name__ == "__main__":
    sys.exit(main())
