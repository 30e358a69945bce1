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

:mod:`.axis` runs 1-3 for one axis, :mod:`.run` all axes and 4, :mod:`.mintime` the min-time
objective on top of :mod:`.axis`; :mod:`.result` holds the result and status types.
"""

from .axis import SOLVERS, objective_value
from .options import resolve
from .run import design
from .result import AxisReport, DesignResult, SolveStatus, WindowReport

__all__ = ["SOLVERS", "AxisReport", "DesignResult", "SolveStatus", "WindowReport", "design", "objective_value",
           "resolve"]
