"""Online passivity filters: the paper's (19) and (36), and the smooth V4 filter.

:func:`filter_problem` runs one of them over a problem's desired profile (batch form) and
returns a :class:`~vicopt.profile.Profile`; :func:`make_stepper` builds the streaming object of
one axis, as a 500 Hz controller would run it.
"""

from __future__ import annotations

from typing import Dict, Iterable, Optional

import numpy as np

from ..errors import InputError
from ..problem import Problem
from ..profile import AxisProfile, Profile
from .paper import MultiLevelFilter, TwoLevelFilter, run, run_two_level
from .native import run_c as native_run
from .smooth import SmoothV4Filter

#: Filter names accepted by the CLI (``--storage``) and their description.
METHODS: Dict[str, str] = {
    "v2": "paper filter (19), V2 conditions (Kronander-Billard)",
    "v4": "paper filter (36), V4 conditions without the gammaddot term",
    "v4-smooth": "second-order V4 filter, exact (30) with the gammaddot term, increases and decreases",
}

__all__ = ["METHODS", "MultiLevelFilter", "TwoLevelFilter", "SmoothV4Filter", "filter_problem",
           "make_stepper", "run", "run_two_level"]


def make_stepper(problem: Problem, axis: str, method: str):
    """Streaming filter of one axis, initialised at the problem's kbar(0), dbar(0).

    Parameters
    ----------
    problem : Problem
        Its mass, beta [1/s], dt [s] and, for ``v2``, alpha [1/s] configure the filter.
    axis : str
        Axis name.
    method : {"v2", "v4", "v4-smooth"}
        Filter (19), filter (36), or the smooth second-order V4 filter.

    Returns
    -------
    MultiLevelFilter or SmoothV4Filter
        ``step(kbar, dbar)`` returns the next (k [N/m], d [N s/m]).

    Raises
    ------
    InputError
        ``method`` is not one of :data:`METHODS`.
    """
    if method not in METHODS:
        raise InputError("storage", method, f"must be one of {', '.join(METHODS)}")
    des = problem.desired_axis(axis)
    k0, d0 = float(des.k[0]), float(des.d[0])
    if method == "v4-smooth":
        return SmoothV4Filter(des.mass, problem.beta, problem.dt, k0, d0,
                              k_max=float(np.max(des.k)), d_max=float(np.max(des.d)))
    alpha = problem.alpha() if method == "v2" else 0.0
    return MultiLevelFilter(method, des.mass, problem.beta, problem.dt, k0, d0, alpha=alpha)


def filter_problem(problem: Problem, method: str, only: Optional[Iterable[str]] = None,
                   native: bool = False) -> Profile:
    """Filter the problem's desired profile with ``method`` (batch form).

    Parameters
    ----------
    problem : Problem
    method : {"v2", "v4", "v4-smooth"}
        The filter (:func:`make_stepper`).
    only : iterable of str, optional
        Filter just these axes (default every axis): each axis is filtered on its own, so the
        axes left out cost nothing.
    native : bool, optional
        ``v4-smooth`` and ``v2``: run the filter in C where it is available (:func:`.native.run_c`,
        the same doubles as the Python step; the designer's start), else in Python (default).

    Returns
    -------
    Profile
        The filter's output on the problem grid, the axes in the order filtered.
    """
    desired = problem.desired_profile()
    axes = {}
    for name in desired.axes if only is None else only:
        des = desired.axes[name]
        out = native_run(method, des.mass, problem.beta, problem.dt, des.k, des.d,
                         problem.alpha() if method == "v2" else 0.0) if native else None
        k, d = out if out is not None else run(make_stepper(problem, name, method), des.k, des.d)
        axes[name] = AxisProfile(k=k, d=d, mass=des.mass)
    prof = Profile(t=desired.t, axes=axes, meta={"method": method, "problem": problem.name})
    return prof
