"""Running one case of a sweep: a task (filter, solve, simulate, loop1d) for each requested method.

``run_case`` is a top-level function of plain data in and plain data out, so that any
``concurrent.futures`` executor (process pool, Dask) can ship it.
"""

from __future__ import annotations

import time
from typing import Dict, List

from ..conditions import check
from ..errors import InputError
from ..filters import METHODS as FILTER_METHODS
from ..filters import filter_problem
from ..metrics import ise, step_times
from ..problem import Problem, problem_from_dict
from ..profile import Profile


def profile_metrics(profile: Profile, desired: Profile) -> Dict[str, object]:
    """Tracking and certificate figures of a profile (one table row's worth)."""
    times = [s.time for s in step_times(profile, desired)]
    finite = [x for x in times if x == x]
    row: Dict[str, object] = {"ise_s": ise(profile, desired),
                              "t90_max_s": max(finite) if finite else float("nan"),
                              "steps_not_reached": len(times) - len(finite)}
    for storage in ("v2", "v4"):
        cert = check(profile, storage)
        row[f"{storage}_holds"] = cert.holds
        row[f"{storage}_min_relative"] = min(cert.min_relative().values())
    return row


def _filter(problem: Problem, method: str) -> Dict[str, object]:
    if method not in FILTER_METHODS:
        raise InputError("methods", method, f"filter methods are {', '.join(FILTER_METHODS)}")
    return profile_metrics(filter_problem(problem, method), problem.desired_profile())


def _solve(problem: Problem, method: str) -> Dict[str, object]:
    from ..designer import design, resolve  # lazy: casadi only when solving

    t0 = time.perf_counter()
    result = design(problem, resolve(problem, {"storage": method}))
    row = profile_metrics(result.profile, problem.desired_profile())
    row.update({"success": result.success, "status": result.status.value, "kkt_error": result.kkt_error,
                "solve_time_s": time.perf_counter() - t0})
    return row


def simulate_row(report: Dict[str, object]) -> Dict[str, object]:
    """The scalar figures of a simulation report (numbers, flags, strings), one table row's worth.

    Lists and mappings of the report are dropped, except the certificate's worst relative margin
    (``profile_certificate_min_relative``, reduced to its minimum) and the number of punctures.
    """
    row = {k: v for k, v in report.items() if isinstance(v, (int, float, str, bool)) and v is not None}
    worst = report.get("profile_certificate_min_relative")
    if isinstance(worst, dict) and worst:
        row["profile_certificate_min_relative"] = float(min(worst.values()))
    if isinstance(report.get("punctures"), list):
        row["punctures"] = len(report["punctures"])
    return row


def _simulate(problem: Problem, method: str) -> Dict[str, object]:
    from ..sim.session import simulate_problem  # lazy: pinocchio and casadi only when simulating

    if method == "all":
        raise InputError("methods", method, "list the simulation methods one by one")
    return simulate_row(simulate_problem(problem, method=method).report)


#: Methods of the ``loop1d`` task: the raw desired profile, the online filters, the energy tank.
LOOP1D_METHODS = ("raw", *FILTER_METHODS, "tank")


def _loop1d(problem: Problem, method: str) -> Dict[str, object]:
    """The profile of ``method`` replayed in the problem's 1-D loop (its ``loop1d`` section), as
    a row of ``vicopt compare``: tracking and certificate figures of the applied profile and the
    closed-loop storage figures (``cl_v4_balance_min_J``, ``cl_v4_drawdown_J``; the tank's too)."""
    from ..sim.loop1d import closed_loop, tank_settings

    if method not in LOOP1D_METHODS:
        raise InputError("methods", method, f"loop1d methods are {', '.join(LOOP1D_METHODS)}")
    desired = problem.desired_profile()
    if method == "tank":
        applied, figures = closed_loop(problem, tank_params=tank_settings(problem))
    else:
        prof = desired if method == "raw" else filter_problem(problem, method)
        applied, figures = closed_loop(problem, profile=prof)
    row = profile_metrics(applied, desired)
    row.update({k: v for k, v in figures.items() if v != ""})
    return row


TASKS = {"filter": _filter, "solve": _solve, "simulate": _simulate, "loop1d": _loop1d}


def run_case(task: str, methods: List[str], problem_data: dict) -> List[Dict[str, object]]:
    """Run every method on one case; failures become rows with an ``error`` column.

    Parameters
    ----------
    task : {"filter", "solve", "simulate"}
        What each method does to the case's problem.
    methods : list of str
        Methods (``v2``, ``v4``, ``v4-smooth``; storages for ``solve``; simulation methods).
    problem_data : dict
        The case's problem mapping.

    Returns
    -------
    list of dict
        One row per method with ``method``, ``wall_s`` [s] and ``error`` ("" on success) besides
        the task's figures.
    """
    problem = problem_from_dict(problem_data)
    rows = []
    for method in methods:
        t0 = time.perf_counter()
        try:
            row = TASKS[task](problem, method)
            row["error"] = ""
        except Exception as exc:
            row = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
        row["method"] = method
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
    return rows
