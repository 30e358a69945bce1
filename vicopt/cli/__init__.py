"""The ``vicopt`` command: thin argument parsing over the package; nothing imports it.

Each sub-command is a module of this package defining ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; modules are found automatically, so a new
capability adds its command without editing this file. Command modules import heavy libraries
(matplotlib, casadi, pinocchio, rosbags) inside ``run`` only, so that ``vicopt --help`` and every
command start fast.

The vocabulary every command shares (the problem first, ``--method`` / ``--storage``, what ``-o``
names, the old spellings kept for one release) is :mod:`vicopt.cli._vocabulary`.

Exit status: 0 success (for ``check``: every condition holds), 1 a result that does not hold or
a computation that failed (:class:`~vicopt.errors.SolveError`), 2 bad input
(:class:`~vicopt.errors.InputError`, bad arguments). Errors are one line on stderr, never a
traceback, and no output file is left behind.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import pkgutil
import signal
import sys
from typing import List, Optional

from .. import __version__
from ..errors import InputError, SolveError, Terminated, clear_signal, note_signal, received_signal
from . import _vocabulary

#: Longest error line printed [characters]; a longer message is cut with a note of its length.
MAX_ERROR_LINE = 500


def _on_signal(signum, frame):
    """Record the signal (see :func:`vicopt.errors.note_signal`), then unwind."""
    note_signal(signum)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def _signal_exit(command: str) -> Optional[int]:
    """The exit status 128 + signum (after its one line) when a termination signal was
    received, else None. Checked on every way out of a command, so that an exception a
    library swallowed (or turned into another error) still ends the run as interrupted."""
    sig = received_signal()
    if sig is None:
        return None
    if sig == signal.SIGINT:
        _error(command, "interrupted", "no partial output left")
    else:
        _error(command, "terminated", f"signal {signal.Signals(sig).name}; no partial output left")
    return 128 + sig


def one_line(text: str, limit: int = MAX_ERROR_LINE) -> str:
    """``text`` on one line (newlines and control characters escaped), at most ``limit`` characters."""
    flat = "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in str(text))
    if len(flat) > limit:
        flat = flat[: limit - 40] + f"... [{len(flat)} characters in all]"
    return flat


def _error(command: str, kind: str, text: str) -> None:
    print(one_line(f"vicopt {command}: {kind}: {text}"), file=sys.stderr)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line with the usage, exit 2
        usage = " ".join(self.format_usage().split())
        usage = usage[len("usage: "):] if usage.startswith("usage: ") else usage
        self.exit(2, one_line(f"{self.prog}: error: {message} (usage: {usage})") + "\n")


def _commands():
    mods = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(mod, "NAME") and hasattr(mod, "run"):
            mods.append(mod)
    return sorted(mods, key=lambda m: getattr(m, "ORDER", 50))


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="vicopt", description="Guaranteed-passive variable impedance profiles: "
                     "check, filter, design, simulate, export.",
                     epilog="The problem file is the first argument of every command that reads one. "
                     + _vocabulary.OUTPUT_RULE)
    parser.add_argument("--version", action="version", version=f"vicopt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for mod in _commands():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.add_argument("--max-samples", type=int, default=None, metavar="N",
                       help="largest time grid accepted, in samples (default 5,000,000 or $VICOPT_MAX_SAMPLES)")
        p.set_defaults(_run=mod.run, _writes=getattr(mod, "WRITES", None), _parser=p)
    return parser


#: argparse destinations that name outputs; every other string argument naming an existing
#: file is an input. A command module may define ``WRITES = {dest: [names]}`` for an output
#: directory and the names it writes there (``name*``: any name with that prefix).
OUTPUT_DESTS = ("output", "outdir", "json", "bag")


def refuse_input_as_output(args, writes=None) -> None:
    """Exit 2 (:class:`~vicopt.atomic.OutputError`) when an output of ``args`` is one of its inputs.

    The one check every command runs before it computes anything (same path, symbolic link or
    hard link: :func:`vicopt.atomic.refuse_overwriting_inputs`).
    """
    from ..atomic import refuse_overwriting_inputs

    writes = writes or {}
    inputs, files, dirs = [], [], []
    for dest, value in vars(args).items():
        if dest.startswith("_") or not isinstance(value, str) or not value:
            continue
        opt = "-o" if dest in ("output", "outdir") else f"--{dest.replace('_', '-')}"
        if dest in OUTPUT_DESTS:
            if dest in writes:
                dirs.append((opt, value, list(writes[dest](args) if callable(writes[dest]) else writes[dest])))
            else:
                files.append((opt, value))
        elif os.path.isfile(value):
            inputs.append(value)
            if dest == "problem":
                inputs.extend(_problem_csv_files(value))
    refuse_overwriting_inputs(inputs, files, dirs)


def _problem_csv_files(path: str) -> List[str]:
    """CSV files read by a problem file's desired signals (relative to the problem file); empty
    when the file cannot be read as YAML (loading it reports that)."""
    from pathlib import Path

    from ..problem import csv_files
    from ..yamlsafe import load_yaml

    try:
        with open(path, "rb") as f:
            if b"csv" not in f.read(1 << 20):
                return []
        data = load_yaml(path)  # strict and bounded: a hostile file is reported when it is loaded
    except (OSError, InputError):
        return []
    base = Path(path).parent
    return [str(p if p.is_absolute() else base / p) for p in csv_files(data)]


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _vocabulary.normalize(args._parser, args)
    clear_signal()
    old = {}
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        try:
            if signal.getsignal(sig) == signal.SIG_IGN:  # nohup, a background job: stays ignored
                continue
            old[sig] = signal.signal(sig, _on_signal)
        except (ValueError, OSError):  # not the main thread
            pass
    try:
        code = _dispatch(args)
        interrupted = _signal_exit(args.command)
        return code if interrupted is None else interrupted
    except (KeyboardInterrupt, Terminated):  # a second signal while reporting the first
        return 128 + (received_signal() or signal.SIGINT)
    finally:
        for sig, handler in old.items():
            with contextlib.suppress(ValueError, OSError, TypeError):
                signal.signal(sig, handler)
        clear_signal()


def _dispatch(args) -> int:
    """Run the command; errors become their one line and exit status. When a termination
    signal was recorded nothing is printed here: :func:`main` reports the signal instead."""

    def report(kind: str, text: str, code: int) -> int:
        if received_signal() is None:
            _error(args.command, kind, text)
        return code

    try:
        if getattr(args, "max_samples", None) is not None:
            if args.max_samples < 3:
                raise InputError("--max-samples", args.max_samples, "must be an integer >= 3")
            os.environ["VICOPT_MAX_SAMPLES"] = str(args.max_samples)  # sweep workers inherit it
        refuse_input_as_output(args, getattr(args, "_writes", None))
        _vocabulary.check_output_kind(args)
        return int(args._run(args) or 0)
    except InputError as exc:
        return report("error", str(exc), 2)
    except SolveError as exc:
        return report("failed", str(exc), 1)
    except KeyboardInterrupt:
        note_signal(signal.SIGINT)  # the default handler's (a caller's own signal setup)
        return 130
    except Terminated as exc:
        note_signal(exc.signum)
        return 128 + exc.signum
    except MemoryError:
        return report("error", "out of memory (a smaller problem, or a lower limit, see the README's limit table)", 2)
    except RecursionError:
        return report("error", "input nested too deeply", 2)
    except OSError as exc:
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        return report("error", f"{exc.strerror or exc}{where}", 2)
    except Exception as exc:
        if os.environ.get("VICOPT_DEBUG") and received_signal() is None:
            raise
        return report("failed", f"internal error {type(exc).__name__}: {exc} (VICOPT_DEBUG=1 shows the traceback)", 1)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
