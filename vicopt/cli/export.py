"""``vicopt export PROBLEM.yaml PROFILE.csv --format csv|json|ros2-bag|c -o OUT``."""

from __future__ import annotations

import math
from typing import Dict, List, Optional

from ..conditions import DEFAULT_RTOL, STORAGES
from ..errors import InputError
from ..export import FORMATS, export
from ..filters import METHODS
from ..problem import load_problem
from ..profile import AXIS_ORDER
from ..profile_io import read_profile_csv
from ._checks import check_rtol
from ._vocabulary import add_output, add_problem_and_profile

#: Latest stamp a ROS 2 ``builtin_interfaces/Time`` holds (int32 seconds) [s].
_MAX_STAMP_S = 2.0**31 - 1

NAME = "export"
HELP = "export a profile as CSV, JSON, a ROS 2 bag for cartesian_vic_controller, or the C filters"
ORDER = 40


def _writes(args):
    """Names written inside ``-o`` (the C export's files), for the input == output check."""
    if args.format == "c":
        from ..export.ccode import SOURCES
        return [*SOURCES, "vic_problem.h"]
    return []


WRITES = {"output": _writes}


def _output_kind(args) -> str:
    """-o is a file for csv and json, a directory for a bag and the C files."""
    return "file" if args.format in ("csv", "json") else "directory"


def _output_suffix(args) -> Optional[str]:
    """The suffix -o must end in: .csv or .json (None for the directory formats)."""
    return f".{args.format}" if args.format in ("csv", "json") else None


def add_arguments(p) -> None:
    add_problem_and_profile(p)
    p.add_argument("--format", required=True, choices=list(FORMATS), help="what to write")
    add_output(p, _output_kind, "a FILE for csv and json (ending in .csv, .json), a DIR for ros2-bag (new) "
               "and c (created if missing)", suffix=_output_suffix)
    p.add_argument("--storage", default="v4", choices=list(STORAGES),
                   help="storage function of the certificate checked and recorded (default %(default)s)")
    p.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help="checker tolerance (default %(default)g)")
    p.add_argument("--allow-failing", action="store_true",
                   help="export even if the profile fails its certificate (csv, json, ros2-bag)")
    p.add_argument("--method", default="v4-smooth", choices=list(METHODS),
                   help="filter law of --format c (default %(default)s)")
    g = p.add_argument_group("ros2-bag options")
    g.add_argument("--topic", default=None,
                   help="topic (default /cartesian_vic_controller/reference_compliant_frame_trajectory)")
    g.add_argument("--frame-id", default="", help="frame_id of the headers (default empty)")
    g.add_argument("--ros-distro", default="jazzy", choices=["humble", "iron", "jazzy"],
                   help="distribution of the std/geometry message definitions (default %(default)s)")
    g.add_argument("--bag-storage", default="sqlite3", choices=["sqlite3", "mcap"])
    g.add_argument("--bag-version", type=int, default=9, choices=[8, 9], help="rosbag2 metadata version")
    g.add_argument("--start-time", type=float, default=0.0,
                   help="stamp of the first sample [s since the epoch] (default 0)")
    g.add_argument("--time-from-start", default="profile", choices=["profile", "zero"],
                   help="time_from_start of each point: t_n (profile) or 0 (default %(default)s)")
    g.add_argument("--pose", type=float, nargs=7, default=None, metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
                   help="constant reference pose [m, unit quaternion] when the problem has no trajectory "
                        "(default identity)")
    g.add_argument("--unnamed-axis", action="append", default=None, metavar="AXIS=MASS,STIFFNESS,DAMPING",
                   help="impedance of an axis the problem does not name (repeatable; default: "
                        "cartesian_vic_controller's example values)")


def parse_unnamed(items: Optional[List[str]], named: List[str]) -> Dict[str, object]:
    """``AXIS=MASS,STIFFNESS,DAMPING`` strings -> {axis: AxisDefault}."""
    from ..export.rosbag import AxisDefault

    out: Dict[str, object] = {}
    for item in items or []:
        axis, sep, rest = item.partition("=")
        axis = axis.strip()
        if not sep or axis not in AXIS_ORDER:
            raise InputError("--unnamed-axis", item, f"expected AXIS=MASS,STIFFNESS,DAMPING with AXIS in "
                             f"{', '.join(AXIS_ORDER)}")
        if axis in named:
            raise InputError("--unnamed-axis", item, f"axis {axis!r} is in the problem; its impedance is the profile's")
        try:
            vals = [float(v) for v in rest.split(",")]
        except ValueError:
            raise InputError("--unnamed-axis", item, "values must be numbers") from None
        if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
            raise InputError("--unnamed-axis", item, "needs three finite numbers MASS,STIFFNESS,DAMPING")
        m, k, d = vals
        if not m > 0 or k < 0 or d < 0:
            raise InputError("--unnamed-axis", item, "needs MASS > 0, STIFFNESS >= 0, DAMPING >= 0")
        out[axis] = AxisDefault(m, k, d)
    return out


def run(args) -> int:
    check_rtol(args.rtol)
    problem = load_problem(args.problem)
    profile = read_profile_csv(args.profile, problem)
    bag_options = None
    if args.format == "ros2-bag":
        last = args.start_time + float(profile.t[-1])
        if not (math.isfinite(args.start_time) and args.start_time >= 0 and last < _MAX_STAMP_S):
            raise InputError("--start-time", args.start_time, f"must be a finite number >= 0 with start + duration "
                             f"< {_MAX_STAMP_S:.4g} s (ROS 2 stamps are int32 seconds)")
        bag_options = {"frame_id": args.frame_id, "distro": args.ros_distro, "storage": args.bag_storage,
                       "version": args.bag_version, "start_ns": int(round(args.start_time * 1e9)),
                       "pose": None if args.pose is None else tuple(args.pose),
                       "unnamed": parse_unnamed(args.unnamed_axis, problem.axis_names),
                       "time_from_start": args.time_from_start}
        if args.topic is not None:
            bag_options["topic"] = args.topic
    try:
        summary = export(args.format, args.output, profile, problem, args.problem, profile_path=args.profile,
                         storage=args.storage, rtol=args.rtol, allow_failing=args.allow_failing,
                         method=args.method, bag_options=bag_options)
    except OSError as exc:
        raise InputError("-o", args.output, f"cannot be written ({exc.strerror or exc})") from None
    print(summary)
    return 0
