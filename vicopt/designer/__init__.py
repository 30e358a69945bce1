"""The offline designer: CasADi-built trajectory optimisation of the fastest passive profile.

``design(problem, options)`` (:mod:`.run`) returns a :class:`DesignResult` (profile, certificate,
status, report). The modules follow the per-axis pipeline:

1. :mod:`.options` (resolved settings) and :mod:`.windows` (where the profile may differ from the
   desired one);
2. :mod:`.transcription` (variables, objective, constraints of one window) with the conditions of
   :mod:`.storages` (the shared formulas of :mod:`vicopt.formulas` on a three-sample stencil) and
   :mod:`.vectorize` (numpy replay of the CasADi stage functions), giving a :mod:`.nlp` problem;
3. the solvers: :mod:`.ipm` (banded interior point), :mod:`.ipopt` (fallback and reference),
   :mod:`.fatrop` (reference), all returning :class:`~.nlp.SolverResult`;
4. :mod:`.certify` (the checker's certificate, the online filter as the floor).

:mod:`.axis` runs 1-3 for one axis (its windows placed, grown and merged; :mod:`.window_solve`
takes one window through 2-3, with the damping coupling of :mod:`.coupling` and V3's held plan of
:mod:`.v3_plan`), :mod:`.run` all axes and 4 (with the objective's lower bounds of :mod:`.bounds`),
:mod:`.mintime` the min-time objective on top of :mod:`.axis`; :mod:`.result` holds the result and
status types.
"""

from .axis import objective_value
from .window_solve import SOLVERS
from .options import resolve
from .run import design
from .result import AxisReport, DesignResult, SolveStatus, WindowReport

__all__ = ["SOLVERS", "AxisReport", "DesignResult", "SolveStatus", "WindowReport", "design", "objective_value",
           "resolve"]
