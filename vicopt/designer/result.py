"""The designer's result: the profile, its certificate, and the solve report."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional

from ..conditions import Certificate
from ..profile import Profile


class SolveStatus(str, enum.Enum):
    """How a design (or one window, or one axis of it) finished, best first.

    - ``converged``: the banded interior point (or the solver asked for) met its tolerance
      (scaled KKT error <= 1e-8 at the final barrier parameter);
    - ``acceptable``: it stopped at the acceptable tolerance (feasible, KKT error <= 1e-4 and
      no longer decreasing, see :mod:`vicopt.designer.ipm`);
    - ``fallback``: the interior point failed and IPOPT, the fallback solver, converged;
    - ``feasible``: no solver converged, but the interior point's last iterate satisfies every
      designed constraint (it keeps its iterates feasible once they are); kept when it holds
      the certificate and tracks at least as well as the filter;
    - ``filter``: no solver produced a certified profile at least as good as the online filter
      on that axis, so the axis is the filter's output (smooth V4 filter for V4, V3 and free
      damping; filter (19) for V2), which is certified and a feasible point of the design;
    - ``failed``: not even the filter's output holds the certificate (not expected).

    The top-level status of a design is the worst over its axes.
    """

    CONVERGED = "converged"
    ACCEPTABLE = "acceptable"
    FALLBACK = "fallback"
    FEASIBLE = "feasible"
    FILTER = "filter"
    FAILED = "failed"

    def __str__(self) -> str:
        return self.value

    @property
    def rank(self) -> int:
        return list(SolveStatus).index(self)

    @property
    def describe(self) -> str:
        return _DESCRIBE[self]

    @staticmethod
    def worst(statuses) -> "SolveStatus":
        return max(statuses, key=lambda s: s.rank, default=SolveStatus.CONVERGED)


_DESCRIBE = {SolveStatus.CONVERGED: "converged",
             SolveStatus.ACCEPTABLE: "converged to the acceptable tolerance",
             SolveStatus.FALLBACK: "finished by the fallback solver (IPOPT)",
             SolveStatus.FEASIBLE: "not converged: a certified feasible iterate",
             SolveStatus.FILTER: "not optimised: the online filter's output",
             SolveStatus.FAILED: "failed"}


def worst_kkt(values) -> float:
    """Largest finite KKT error of a list (NaN when none is finite)."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return max(finite) if finite else float("nan")


@dataclass(frozen=True)
class WindowReport:
    """One optimised window: samples lo .. hi, times [s], solver outcome."""

    lo: int
    hi: int
    t_lo: float
    t_hi: float
    iterations: int
    status: SolveStatus
    objective: float
    switches: tuple = ()  # desired switch samples inside the window
    kkt_error: float = float("nan")
    solver: str = "ipm"
    detail: str = ""  # the solver's own message(s)


@dataclass(frozen=True)
class AxisReport:
    """Per-axis outcome.

    ``lead_s`` lists, for each desired switch, how long before the switch [s] the designed
    stiffness leaves the previous level for good (by more than 0.1 % of the step; 0 for a
    causal design; NaN if the previous level was never reached); ``arrival_s`` the time after the switch at which k first comes within 0.1 %
    of the new level (NaN if it does not before the next switch).
    """

    axis: str
    damping: str
    windows: List[WindowReport]
    switch_times: List[float]
    lead_s: List[float]
    arrival_s: List[float]
    note: str = ""
    status: SolveStatus = SolveStatus.CONVERGED
    kkt_error: float = float("nan")
    detail: str = ""  # why the axis is not "converged" (solver messages, certificate)


@dataclass(frozen=True)
class DesignResult:
    """Outcome of :func:`vicopt.designer.design`.

    Attributes
    ----------
    profile : Profile
        Designed samples on the problem grid (V3: ``b`` in ``extra`` of each axis).
    storage, objective, solver : str
    objective_value : float
        Sum over axes and windows of the solver's objective [s].
    ise : float
        :func:`vicopt.metrics.ise` against the desired profile [s].
    certificate : Certificate
        The checker's verdict for ``storage`` (V2 with the profile's own alpha).
    success : bool
        The certificate holds (every status but ``failed``).
    status : SolveStatus
        Worst over the axes (see :class:`SolveStatus`).
    kkt_error : float
        Largest final KKT error over the optimised windows (NaN if none was optimised).
    detail : str
        Solver messages of the windows that did not converge, and why an axis is the filter's
        output; empty when everything converged.
    iterations : int
        Total solver iterations.
    build_s, solve_s : float
        Wall time of building the problems and of solving them (incl. the check) [s].
    axes : dict of AxisReport
    alpha : float or None
        alpha of V2 / V3 [1/s] used by the design.
    """

    profile: Profile
    storage: str
    objective: str
    solver: str
    objective_value: float
    ise: float
    certificate: Certificate
    success: bool
    status: SolveStatus
    iterations: int
    build_s: float
    solve_s: float
    axes: Dict[str, AxisReport] = field(default_factory=dict)
    alpha: Optional[float] = None
    options: Dict[str, object] = field(default_factory=dict)
    kkt_error: float = float("nan")
    detail: str = ""

    @property
    def summary(self) -> str:
        """One line: the status, its KKT error and, if any, the detail."""
        kkt = "n/a" if not math.isfinite(self.kkt_error) else f"{self.kkt_error:.2g}"
        line = f"status {self.status.value} ({self.status.describe}), KKT error {kkt}"
        return line + (f": {self.detail}" if self.detail else "")
