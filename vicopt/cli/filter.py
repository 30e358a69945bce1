"""``vicopt filter PROBLEM.yaml --method v2|v4|v4-smooth -o OUT.csv``."""

from __future__ import annotations

import argparse

from ..filters import METHODS, filter_problem
from ..problem import load_problem
from ..profile_io import write_profile_csv
from ._vocabulary import DeprecatedAlias, add_output, add_problem

NAME = "filter"
HELP = "filter a problem's desired profile online (paper (19), (36), or the smooth V4 filter)"
ORDER = 10


def add_arguments(p) -> None:
    add_problem(p)
    p.add_argument("--method", choices=list(METHODS), default=None,
                   help="v2: filter (19); v4: filter (36); v4-smooth: second-order V4 filter")
    p.add_argument("--storage", dest="method", choices=list(METHODS), action=DeprecatedAlias, new="--method",
                   help=argparse.SUPPRESS)
    p.set_defaults(_required=("method",))
    add_output(p, "file", "the filtered profile, a .csv file", suffix=".csv")


def run(args) -> int:
    problem = load_problem(args.problem)
    profile = filter_problem(problem, args.method)
    write_profile_csv(profile, args.output)
    print(f"wrote {args.output}: {len(profile.t)} samples, axes {', '.join(profile.axes)}, filter {args.method}")
    return 0
