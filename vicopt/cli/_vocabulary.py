"""One vocabulary for every command, and the old spellings kept for one release.

- ``--method`` names what produces a profile (a filter, the designer, the tank); ``--storage``
  only a storage function (V1..V4). ``filter --storage v4-smooth`` is the old spelling of
  ``filter --method v4-smooth``.
- The problem file is the first positional argument of every command that reads one:
  ``vicopt check PROBLEM PROFILE``, ``vicopt export PROBLEM PROFILE``. The old
  ``vicopt check PROFILE --problem PROBLEM`` is accepted.
- ``-o`` / ``--output`` follows one rule, :data:`OUTPUT_RULE` (printed by ``vicopt --help``):
  a FILE for the commands that write one file (``filter``, ``solve``, ``export --format
  csv|json``; its name ends in the format's suffix, ``.csv`` or ``.json``), a DIR for the
  commands that write several (the others). The wrong kind is refused with one line (exit 2):
  an existing directory, a name ending in a separator or without the suffix where a FILE is
  due; an existing file or a name with a file suffix where a DIR is due. ``--outdir``
  (``demo``, ``sweep``) is the old spelling of ``-o``.

Old spellings work in vicopt 0.1 and print one deprecation note on stderr; they will be removed
in 0.2.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Optional

from ..errors import InputError

#: Release that removes the old spellings.
REMOVED_IN = "0.2"

#: Suffixes that mark a path as a file name (refused where a directory is expected).
FILE_SUFFIXES = (".csv", ".json", ".yaml", ".yml", ".md", ".png", ".txt", ".parquet")

#: The rule ``-o`` follows in every command, as ``vicopt --help`` states it.
#: ``tests/test_cli_vocabulary.py`` checks it against what each command declares.
OUTPUT_RULE = ("-o names what a command writes: a FILE where the command writes one file (filter, solve, "
               "export --format csv|json; the name ends in .csv, or .json for export --format json; solve "
               "writes its JSON report beside it), a DIR where it writes several (audit, compare, demo, "
               "simulate, sweep, export --format ros2-bag|c; the names inside are fixed). The other kind is "
               "refused with one line, exit 2: a directory, or a name without the suffix, where a FILE is "
               "due; an existing file, or a name with a file suffix, where a DIR is due.")


class DeprecatedAlias(argparse.Action):
    """An old option spelling: stores into the new destination and records a note."""

    def __init__(self, option_strings, dest, new: str = "", **kwargs):
        self.new = new
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        notes = getattr(namespace, "_deprecations", None) or []
        notes.append(f"{option_string} is deprecated, use {self.new} (removed in vicopt {REMOVED_IN})")
        namespace._deprecations = notes


def add_problem(p, help_text: str = "problem file (YAML)") -> None:
    """The problem file, first positional argument."""
    p.add_argument("problem", help=help_text)


def add_problem_and_profile(p) -> None:
    """``PROBLEM PROFILE`` positionals; the old ``PROFILE --problem PROBLEM`` form still parses."""
    p.add_argument("problem", help="problem file (YAML) the profile belongs to")
    p.add_argument("profile", nargs="?", help="profile CSV (t, k_A, d_A, ...) on the problem's grid")
    p.add_argument("--problem", dest="_problem_option", default=None, help=argparse.SUPPRESS)


def add_output(p, kind, help_text: str, suffix=None) -> None:
    """``-o/--output`` naming a file or a directory; ``--outdir`` is the old spelling.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    kind : {"file", "directory"} or callable
        What ``-o`` names; a callable of the parsed arguments when it depends on them
        (``export --format``).
    help_text : str
        Help of ``-o``.
    suffix : str or callable, optional
        The suffix a FILE must end in (``.csv``), or a callable of the parsed arguments giving
        it (None: the command writes no file with ``-o`` then).
    """
    metavar = {"file": "FILE", "directory": "DIR"}.get(kind, "FILE|DIR") if isinstance(kind, str) else "FILE|DIR"
    p.add_argument("-o", "--output", default=None, metavar=metavar, help=help_text)
    if kind == "directory":
        p.add_argument("--outdir", dest="output", action=DeprecatedAlias, new="-o", help=argparse.SUPPRESS)
    p.set_defaults(_output_kind=kind, _output_suffix=suffix)


def normalize(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Map old spellings onto the new ones, print their notes, and check required options."""
    if getattr(args, "_problem_option", None) is not None:
        if args.profile is not None:
            parser.error("give the problem once: PROBLEM PROFILE (the --problem form is deprecated)")
        args.profile, args.problem = args.problem, args._problem_option
        notes = getattr(args, "_deprecations", None) or []
        notes.append(f"{args.command} PROFILE --problem PROBLEM is deprecated, use {args.command} PROBLEM PROFILE "
                     f"(removed in vicopt {REMOVED_IN})")
        args._deprecations = notes
    if hasattr(args, "profile") and hasattr(args, "_problem_option") and args.profile is None:
        parser.error(f"{args.command} needs PROBLEM PROFILE")
    for dest in getattr(args, "_required", ()):
        if getattr(args, dest, None) is None:
            parser.error(f"the following arguments are required: --{dest.replace('_', '-')}")
    if hasattr(args, "_output_kind") and args.output is None:
        parser.error("the following arguments are required: -o/--output")
    for note in getattr(args, "_deprecations", None) or []:
        print(f"vicopt {args.command}: note: {note}", file=sys.stderr)


def check_output_kind(args: argparse.Namespace) -> None:
    """Refuse ``-o`` of the wrong kind with one line (exit 2)."""
    kind = getattr(args, "_output_kind", None)
    if kind is None or not getattr(args, "output", None):
        return
    if callable(kind):
        kind = kind(args)
    path = str(args.output)
    suffix = getattr(args, "_output_suffix", None)
    if callable(suffix):
        suffix = suffix(args)
    if kind == "file":
        if os.path.isdir(path) or path.endswith((os.sep, "/")):
            raise InputError("-o", path, f"is a directory, not a file; vicopt {args.command} writes one file "
                             "here: give the file's path")
        if suffix and not path.lower().endswith(suffix):
            raise InputError("-o", path, f"must be a file name ending in {suffix}: vicopt {args.command} writes "
                             f"one {suffix} file here (a DIR is -o of the commands that write several files)")
    elif kind == "directory":
        if os.path.isfile(path):
            raise InputError("-o", path, f"is a file, not a directory; vicopt {args.command} writes a directory "
                             "here: give its path")
        if path.lower().endswith(FILE_SUFFIXES):
            raise InputError("-o", path, f"looks like a file name, not a directory; vicopt {args.command} "
                             "writes a directory here")


def output_kind_of(args: argparse.Namespace) -> Optional[str]:
    """``file`` or ``directory`` for this invocation (None when the command writes nothing)."""
    kind = getattr(args, "_output_kind", None)
    return kind(args) if callable(kind) else kind
