"""Write the crane's URDF for a load case (robot_state_publisher, Foxglove, Pinocchio)."""
import sys
from pathlib import Path

from crane_twin.cases import DEFAULT_CASE, parse_case
from crane_twin.errors import CraneTwinError
from crane_twin.outputs import atomic_write_text


def add_arguments(parser):
    parser.add_argument("--case", default=DEFAULT_CASE, help=f"load case, e.g. {DEFAULT_CASE} (see `crane-twin cases`); "
                        "a loaded case (-F) carries the log at its offset d")
    parser.add_argument("--config", type=Path, default=None, help="parameter file in config/crane.yaml's format")
    parser.add_argument("--out", type=Path, default=None,
                        help="write to this file, replacing it if it exists (default: standard output)")


def run(args) -> int:
    from crane_twin.model.parameters import load_parameters
    from crane_twin.robot.urdf import urdf_xml

    case = parse_case(args.case)
    text = urdf_xml(load_parameters(args.config), case)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CraneTwinError(f"cannot write {args.out}: {exc.strerror}") from None
    atomic_write_text(args.out, text, CraneTwinError)  # a reader never sees half a file
    print(f"wrote {args.out} ({case.name})", file=sys.stderr)
    return 0
