"""``vicopt solve PROBLEM.yaml --storage v4|v2|v3 [--objective track|min-time] -o OUT.csv``.

Writes the designed profile (CSV, core format; V3 adds the ``b_A`` columns) and ``OUT.json``
beside it (storage, objective and its value, ISE, the checker's per-condition minimum margins,
solver, iterations, status and KKT error, build and solve times, per-axis windows and lead
times). The status is one of converged / acceptable / fallback / filter (see
:class:`vicopt.designer.SolveStatus`); a design whose result fails the check (status
``failed``) writes nothing and exits 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from typing import TYPE_CHECKING

from ..errors import InputError, SolveError
from ._vocabulary import add_output, add_problem

if TYPE_CHECKING:  # the designer (casadi) is imported in run() only, to keep start-up fast
    from ..designer import DesignResult

#: ``vicopt.designer.SOLVERS`` (a test keeps them equal)
SOLVER_NAMES = ("ipm", "ipopt", "fatrop")

NAME = "solve"
HELP = "design the optimal passive profile offline (CasADi; V4, V2 or V3 conditions as hard constraints)"
ORDER = 30


def add_arguments(p) -> None:
    add_problem(p)
    p.add_argument("--storage", choices=["v4", "v2", "v3"], default=None,
                   help="storage function designed for (default: the file's design.storage, else v4)")
    p.add_argument("--objective", choices=["track", "min-time"], default=None,
                   help="track: int ((kbar - k)/dk)^2 dt; min-time: earliest arrival of one transition")
    add_output(p, "file", "the designed profile, a .csv file (the JSON report goes beside it, OUT.json)",
               suffix=".csv")
    p.add_argument("--json", default=None, help="report path (default: OUT with suffix .json)")
    p.add_argument("--causal", action=argparse.BooleanOptionalAction, default=None,
                   help="no change before each desired switch (default: non-causal)")
    p.add_argument("--never-above-desired", action=argparse.BooleanOptionalAction, default=None,
                   help="k <= kbar at every sample")
    p.add_argument("--damping", choices=["coupled", "free"], default=None,
                   help="coupled: d follows k; free: d is optimised too (tracked with a weight)")
    p.add_argument("--d-min", type=float, default=None, help="free damping: lower bound on d [N s/m]")
    p.add_argument("--damping-weight", type=float, default=None, help="free damping: weight of the d tracking term")
    p.add_argument("--regularisation", type=float, default=None, help="rho [s^4] of the curvature term")
    p.add_argument("--solver", choices=list(SOLVER_NAMES), default=None,
                   help="ipm (default, banded), ipopt or fatrop (references)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _finite(x):
    return x if isinstance(x, (int, str, bool)) or x is None or math.isfinite(x) else None


def report_dict(res: DesignResult, problem_name: str, wall_s: float) -> dict:
    """The JSON report of a design result."""
    return {
        "problem": problem_name,
        "storage": res.storage,
        "objective": res.objective,
        "objective_value": res.objective_value,
        "ise": res.ise,
        "alpha": res.alpha,
        "solver": res.solver,
        "status": res.status.value,
        "status_description": res.status.describe,
        "kkt_error": _finite(res.kkt_error),
        "status_detail": res.detail,
        "success": res.success,
        "iterations": res.iterations,
        "build_s": res.build_s,
        "solve_s": res.solve_s,
        "wall_s": wall_s,
        "options": res.options,
        "certificate": {"storage": res.certificate.storage, "holds": res.certificate.holds,
                        "rtol": res.certificate.rtol, "alpha": res.certificate.alpha,
                        "min_relative": res.certificate.min_relative(), "margins": res.certificate.rows()},
        "axes": {name: _axis_dict(a) for name, a in res.axes.items()},
    }


def _axis_dict(a) -> dict:
    """One axis of the report. Per-switch lists (switch times, lead, arrival) and the window list
    are given in full up to MAX_LISTED entries and are null beyond; the summaries (count, worst,
    median, not reached) are always there, so a continuous profile's report stays small."""
    from ..metrics import MAX_LISTED, summarise

    listed = len(a.switch_times) <= MAX_LISTED
    wins = [{"t_lo_s": w.t_lo, "t_hi_s": w.t_hi, "samples": w.hi - w.lo + 1, "iterations": w.iterations,
             "status": w.status.value, "solver": w.solver, "kkt_error": _finite(w.kkt_error), "detail": w.detail}
            for w in a.windows]
    statuses: dict = {}
    for w in wins:
        statuses[w["status"]] = statuses.get(w["status"], 0) + 1
    return {"status": a.status.value, "kkt_error": _finite(a.kkt_error), "status_detail": a.detail,
            "damping": a.damping, "note": a.note,
            "switches": {"count": len(a.switch_times), "listed": listed,
                         "lead_s": summarise(a.lead_s, a.switch_times),
                         "arrival_s": summarise(a.arrival_s, a.switch_times)},
            "switch_times_s": a.switch_times if listed else None,
            "lead_s": [_finite(v) for v in a.lead_s] if listed else None,
            "arrival_s": [_finite(v) for v in a.arrival_s] if listed else None,
            "windows_summary": {"count": len(wins), "samples": sum(w["samples"] for w in wins),
                                "iterations_max": max((w["iterations"] for w in wins), default=0),
                                "statuses": statuses},
            "windows": wins if len(wins) <= MAX_LISTED else None}


class _Progress:
    """A one-line progress display on stderr (rich) for long solves."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self.console = None
        self.t0 = time.perf_counter()
        if self.enabled:
            from rich.console import Console
            self.console = Console(stderr=True)

    def __call__(self, it: int, mu: float, kkt: float) -> None:
        if self.console is not None and it % 10 == 0 and time.perf_counter() - self.t0 > 1.0:
            self.console.print(f"  [dim]iteration {it:4d}  mu {mu:8.1e}  KKT error {kkt:8.1e}"
                               f"  {time.perf_counter() - self.t0:6.1f} s[/dim]", end="\r")


def run(args) -> int:
    from ..designer import design, resolve
    from ..metrics import per_switch_text
    from ..problem import load_problem
    from ..atomic import OutputSet, refuse_overwriting_inputs
    from ..profile_io import profile_to_csv_text

    problem = load_problem(args.problem)
    for flag in ("d_min", "damping_weight", "regularisation"):
        v = getattr(args, flag)
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise InputError(f"--{flag.replace('_', '-')}", v, "must be a finite number >= 0")
    opts = resolve(problem, {"storage": args.storage, "objective": args.objective, "causal": args.causal,
                             "never_above_desired": args.never_above_desired, "damping": args.damping,
                             "d_min": args.d_min, "damping_weight": args.damping_weight,
                             "regularisation": args.regularisation, "solver": args.solver})
    out = Path(args.output)
    js = Path(args.json) if args.json else out.with_suffix(".json")
    if js.resolve() == out.resolve():
        raise InputError("--json", str(js), "must differ from the profile output")
    refuse_overwriting_inputs([args.problem], [("-o", out), ("--json", js)])
    t0 = time.perf_counter()
    res = design(problem, opts, progress=_Progress(not args.quiet))
    wall = time.perf_counter() - t0
    if not res.success:
        raise SolveError(f"{opts.storage} design of {problem.name}: {res.summary}; nothing written")
    text = profile_to_csv_text(res.profile)
    from ..sampled import HELD_CERTIFICATE, held_plan_note, sampled_summary, summary_text
    # V2: with the design's alpha (a fraction below min d / max m, designer.storages.SAMPLED_ALPHA);
    # V4: the held V3 storage (docs/sampled.md), which the designer certifies; V3: the held V3
    # storage with the design's own b, whose conditions the V3 design imposes where it plans for it
    held = HELD_CERTIFICATE.get(res.storage, res.storage)
    sampled = sampled_summary(res.profile, held, res.alpha)
    notes = []
    if sampled is not None:
        if res.storage in ("v4", "v3"):  # axes without a held plan: the design does not impose it there
            for n in problem.axis_names:
                des = problem.desired_axis(n)
                note = held_plan_note(des.k, des.d, des.mass, problem.dt)
                if note:
                    notes.append(f"{n}: {note}; the design does not impose the held conditions on this axis")
        sampled = {"storage": held, **sampled, "notes": notes}
    rep = json.dumps({**report_dict(res, problem.name, wall), "sampled": sampled}, indent=2, default=float)
    with OutputSet(inputs=[args.problem]) as staged:  # both files or neither
        staged.write_text(out, text, "-o")
        staged.write_text(js, rep, "--json")
    cert = res.certificate.min_relative()
    leads = "; ".join(per_switch_text(a.lead_s, a.switch_times, n, fmt=".3g") for n, a in res.axes.items())
    print(f"wrote {out} and {js}: storage {res.storage}, objective {res.objective} = {res.objective_value:.6g}, "
          f"ISE {res.ise:.6g} s, {res.iterations} iterations, {wall:.3f} s ({res.solver}), {res.summary}")
    print(f"  certificate {res.storage}: HOLDS, min relative margins "
          + ", ".join(f"{c} {v:.3g}" for c, v in cert.items()))
    print(f"  sampled (zero-order hold) {held}: {summary_text(sampled)}")
    for note in notes:
        print(f"  {note}")
    print(f"  starts before each switch by [s]: {leads}" + ("" if not opts.causal else " (causal)"))
    return 0
