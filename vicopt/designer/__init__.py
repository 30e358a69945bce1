"""The offline designer: CasADi-built trajectory optimisation of the fastest passive profile.

``design(problem, options)`` returns a :class:`DesignResult` (profile, certificate, report).
Modules: :mod:`.options` (resolved settings), :mod:`.windows` (where to optimise),
:mod:`.stencil` and :mod:`.storage_v2` / :mod:`.storage_v3` / :mod:`.storage_v4` (conditions as
strategy functions on one three-sample stencil), :mod:`.transcription` (variables, objective,
constraints of one window), :mod:`.vectorize` (numpy replay of CasADi stage functions),
:mod:`.ipm` (banded interior point), :mod:`.ipopt` and :mod:`.fatrop` (references), :mod:`.mintime`
(min-time objective), :mod:`.result`.
"""

from .design import SOLVERS, design, objective_value
from .options import resolve
from .result import AxisReport, DesignResult, SolveStatus, WindowReport

__all__ = ["SOLVERS", "AxisReport", "DesignResult", "SolveStatus", "WindowReport", "design", "objective_value",
           "resolve"]
