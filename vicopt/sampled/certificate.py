"""The sampled-data certificate of a profile: per-axis results, the check, its report.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Union

import numpy as np

from ..conditions import DEFAULT_RTOL, profile_alpha, WorstSample
from ..errors import InputError
from ..profile import Profile
from .held import held_b_refusal, held_plan_note, held_refusal, held_storage, held_storage_b
from .margins import period_margins, storage_margins
from .storages import FORCES, HELD_STORAGE, PROFILE_B_STORAGE, SAMPLED_CHECKS, storage_matrices

#: Floor of a period's tolerance relative to rtol [-]: the margins are computed to about 1e-12
#: absolute (:func:`.margins._min_eig_sym3`), i.e. 1e-6 rtol at the default rtol 1e-6, so a margin
#: above -rtol * MARGIN_FLOOR is zero to the check's own accuracy (it decides where the loop
#: dissipates less than that per period, e.g. d = 0 everywhere, where dt max(d)/m is 0).
MARGIN_FLOOR = 1e-6


# ----------------------------------------------------------------- results
@dataclass(frozen=True)
class SampledAxis(WorstSample):
    """Sampled-data margins of one axis.

    ``margin[n]`` [-] belongs to period [t_n, t_{n+1}) (``t`` are the period starts [s]);
    ``storage_margin[n]`` [-] to the storage at sample n. ``min_margin`` and ``t_min``
    (:class:`~vicopt.conditions.WorstSample`) are the worst period's margin, a fraction of the
    storage's scale [-], and its start [s].
    """

    axis: str
    storage: str
    force: str
    t: np.ndarray
    margin: np.ndarray
    tolerance: float
    t_samples: np.ndarray
    storage_margin: np.ndarray
    rtol: float
    #: epsilon of the held V3 storage (``v3-held``: b = (1 - epsilon) d) [-]; None otherwise
    epsilon: Optional[float] = None
    #: why the storage does not exist on this axis (``v3-held`` where b = 0: :func:`held_refusal`);
    #: the axis then fails whatever its margins. None: it exists.
    reason: Optional[str] = None
    #: a remark that does not change the verdict (``v3-held`` without a held plan:
    #: :func:`held_plan_note`); None otherwise
    note: Optional[str] = None

    @property
    def n_violations(self) -> int:
        """Periods whose margin is below -tolerance or not finite (a NaN margin never passes)."""
        return int(np.sum(~(np.isfinite(self.margin) & (self.margin >= -self.tolerance))))

    @property
    def min_storage_margin(self) -> float:
        return float(np.min(self.storage_margin))

    @property
    def n_storage_violations(self) -> int:
        return int(np.sum(~(np.isfinite(self.storage_margin) & (self.storage_margin >= -self.rtol))))

    @property
    def holds(self) -> bool:
        return self.reason is None and self.n_violations == 0 and self.n_storage_violations == 0

    def row(self) -> Dict[str, object]:
        """The axis's verdict as a report row: worst period margin [-] and its time [s], tolerance, violations, the
        storage's own margin, ``holds``, epsilon, ``reason`` and ``note``."""
        i = int(np.argmin(self.storage_margin))
        return {"axis": self.axis, "min_margin": self.min_margin, "t_min_s": self.t_min,
                "tolerance": self.tolerance, "violations": self.n_violations,
                "storage_min_margin": self.min_storage_margin,
                "storage_t_min_s": float(self.t_samples[i]),
                "storage_violations": self.n_storage_violations, "holds": self.holds,
                "epsilon": self.epsilon, "reason": self.reason, "note": self.note}


@dataclass(frozen=True)
class SampledCertificate:
    """Verdict of the sampled-data check for one storage (all axes)."""

    storage: str
    force: str
    rtol: float
    alpha: Optional[float]
    dt: float
    axes: List[SampledAxis] = field(default_factory=list)

    @property
    def holds(self) -> bool:
        return all(a.holds for a in self.axes)

    @property
    def min_margin(self) -> float:
        return min(a.min_margin for a in self.axes)

    def rows(self) -> List[Dict[str, object]]:
        """:meth:`SampledAxis.row` of every axis."""
        return [a.row() for a in self.axes]

    def to_dict(self) -> Dict[str, object]:
        """The certificate as a JSON-ready dict (storage, force model, rtol, alpha [1/s], dt [s], the rows)."""
        return {"storage": self.storage, "sampled": True, "force": self.force, "holds": self.holds,
                "rtol": self.rtol,
                "alpha": self.alpha, "dt_s": self.dt, "axes": self.rows()}


def period_tolerance(d: np.ndarray, m: float, dt: float, rtol: float) -> float:
    """The tolerance of one axis's period margins [-]: rtol max(dt max(d)/m, MARGIN_FLOOR).

    dt d/m is the order of the fraction of the storage's scale that a damped loop dissipates per
    period; MARGIN_FLOOR is the margins' own accuracy (relative to rtol), which decides where
    the damping is 0 or so light that dt max(d)/m falls below it.

    Parameters
    ----------
    d : ndarray, shape (N + 1,)
        Held damping [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    rtol : float
        The check's relative tolerance (>= 0).
    """
    return rtol * max(dt * max(float(np.max(d)), 0.0) / m, MARGIN_FLOOR)


def require_b_column(profile: Profile, field: str = "storage") -> None:
    """Refuse (:class:`InputError` on ``field``) a profile without the ``b`` column on every axis,
    which the held V3 storage with the profile's own b (``v3``, :func:`held_storage_b`) needs.

    Parameters
    ----------
    profile : Profile
        The profile to be checked.
    field : str
        The name the error gives (``--storage`` from the CLI).
    """
    no_b = [n for n, ax in profile.axes.items() if "b" not in ax.extra]
    if no_b:
        raise InputError(field, PROFILE_B_STORAGE, f"the sampled V3 check uses the profile's own b (column "
                         f"b_{no_b[0]}), which axis {no_b[0]} does not have; a V4-type profile is certified "
                         f"held by {HELD_STORAGE}")


def check_sampled(profile: Profile, storage: str, rtol: float = DEFAULT_RTOL,
                  alpha: Optional[float] = None, force: str = "held",
                  reuse_repeats: bool = True) -> SampledCertificate:
    """The sampled-data certificate of a profile held over each period (module docstring).

    Parameters
    ----------
    profile : Profile
        Samples on the controller grid (at least 2).
    storage : {"v4", "v2", "v3-held", "v3"}
        Storage at the samples: V4 (28) with the central-difference damping rate, V2 (10), the
        held V3 storage of a V4-type profile (:func:`held_storage`), or the held V3 storage with
        the profile's own b column (a V3 design; :func:`held_storage_b`).
    rtol : float
        A period holds when its margin >= -rtol * max(dt * max(d)/m, 1e-6)
        (:func:`period_tolerance`); the storage when its margin >= -rtol.
    alpha : float, optional
        alpha of V2 [1/s]; default :func:`vicopt.conditions.profile_alpha`.
    force : {"held", "none"}
        Held external force (the certificate) or none (the free response).
    reuse_repeats : bool
        Compute each run of identical consecutive periods once (:func:`period_margins`; the
        same margins, bit for bit); False computes every period.
    """
    def margins(k: np.ndarray, d: np.ndarray, m: float, dt: float, P: np.ndarray,
                port: Union[str, None]) -> np.ndarray:
        return period_margins(k, d, m, dt, P, port=port, force=force, reuse_repeats=reuse_repeats)

    return check_with(profile, storage, margins, rtol, alpha, force)


#: margins(k, d, m, dt, P, port) -> the relative margin of every period, shape (N,) [-]
MarginsFunction = Callable[[np.ndarray, np.ndarray, float, float, np.ndarray, Union[str, None]], np.ndarray]


def check_with(profile: Profile, storage: str, margins: MarginsFunction, rtol: float = DEFAULT_RTOL,
               alpha: Optional[float] = None, force: str = "held") -> SampledCertificate:
    """The per-axis certificate of :func:`check_sampled` with the period's margins given as a function.

    Shared by :func:`check_sampled` (a held impedance, :func:`period_margins`) and
    :func:`vicopt.sampled.torque.check_held_torque` (a held torque): the arguments' checks, the
    storages (with the held V3 storage's refusal and plan note), the tolerance and the storage
    check are the same; only the forms of a period differ.

    Parameters
    ----------
    profile : Profile
        Samples on the controller grid (at least 2).
    storage : {"v4", "v2", "v3-held", "v3"}
        Storage at the samples (:func:`check_sampled`).
    margins : callable
        ``margins(k, d, m, dt, P, port)`` with k, d of shape (N + 1,) [N/m], [N s/m], m [kg],
        dt [s], P of shape (N + 1, 2, 2) and port "best" (v3-held, v3) or None: the relative margin
        of every period, shape (N,) [-].
    rtol : float
        Tolerance (:func:`check_sampled`).
    alpha : float, optional
        alpha of V2 [1/s]; default :func:`vicopt.conditions.profile_alpha`.
    force : {"held", "none"}
        Force model the margins were computed for (recorded in the result).

    Returns
    -------
    SampledCertificate
    """
    if storage not in SAMPLED_CHECKS:
        raise InputError("storage", storage, f"the sampled check supports {', '.join(SAMPLED_CHECKS)}")
    if storage == PROFILE_B_STORAGE:
        require_b_column(profile)
    if profile.n_samples < 2:
        raise InputError("profile", profile.n_samples, "needs at least 2 samples (one period)")
    if not rtol >= 0:
        raise InputError("rtol", rtol, "must be >= 0")
    if force not in FORCES:
        raise InputError("force", force, f"must be one of {', '.join(FORCES)}")
    a = profile_alpha(profile) if (alpha is None and storage == "v2") else alpha
    dt = profile.dt
    out: List[SampledAxis] = []
    for name, ax in profile.axes.items():
        k, d, m = np.asarray(ax.k, float), np.asarray(ax.d, float), float(ax.mass)
        port, eps, reason, note = None, None, None, None
        if storage == HELD_STORAGE:
            P, eps = held_storage(k, d, m, dt)
            port = "best"
            reason = held_refusal(k, d, m, dt, eps, profile.t)
            note = held_plan_note(k, d, m, dt)
        elif storage == PROFILE_B_STORAGE:
            b = np.asarray(ax.extra["b"], float)
            P = held_storage_b(k, d, b, m, dt)
            port = "best"
            reason = held_b_refusal(d, b, profile.t, rtol)
        else:
            P = storage_matrices(k, d, m, dt, storage, a)
        mu = margins(k, d, m, dt, P, port)
        tol = period_tolerance(d, m, dt, rtol)
        # v3-held: the last storage is the smallest of its family, singular by construction
        last = -1 if storage in (HELD_STORAGE, PROFILE_B_STORAGE) and profile.n_samples > 2 else None
        out.append(SampledAxis(name, storage, force, profile.t[:-1], mu, tol, profile.t[:last],
                               storage_margins(P[:last], k[:last], m, d[:last], dt), rtol, eps,
                               reason, note))
    return SampledCertificate(storage, force, rtol, a if storage == "v2" else None, dt, out)


def format_sampled(cert: SampledCertificate) -> str:
    """Text table of a sampled certificate (for the CLI)."""
    head = (f"storage {cert.storage}, sampled (zero-order hold, dt {cert.dt:g} s, force {cert.force}): "
            f"{'HOLDS' if cert.holds else 'FAILS'} (rtol {cert.rtol:g}")
    head += f", alpha {cert.alpha:.6g} 1/s)" if cert.alpha is not None else ")"
    lines = [head, f"{'axis':<5} {'worst period':>13} {'at t [s]':>10} {'violations':>10} "
                   f"{'storage>=0':>11} {'at t [s]':>10} {'violations':>10}  status"]
    for r in cert.rows():
        lines.append(f"{r['axis']:<5} {r['min_margin']:>13.4g} {r['t_min_s']:>10.3f} {r['violations']:>10d} "
                     f"{r['storage_min_margin']:>11.4g} {r['storage_t_min_s']:>10.3f} "
                     f"{r['storage_violations']:>10d}  {'ok' if r['holds'] else 'FAIL'}")
    for r in cert.rows():
        if r.get("reason"):
            lines.append(f"{r['axis']}: {cert.storage} does not apply: {r['reason']}")
        if r.get("note"):
            lines.append(f"{r['axis']}: {r['note']}")
    eps = [f"{r['axis']} {r['epsilon']:.4g}" for r in cert.rows() if r.get("epsilon") is not None]
    if eps:
        lines.append("held V3 storage (23): b = (1 - eps) d, p = k + b d/m - bdot (1 - dt d/(2m)) - dt b k/m; "
                     "eps per axis: " + ", ".join(eps))
    if cert.storage == PROFILE_B_STORAGE:
        lines.append("held V3 storage (23) with the profile's own b (its b column): "
                     "p = k + b d/m - bdot (1 - dt d/(2m)) - dt b k/m")
    over = "states and held forces" if cert.force == "held" else "states (no external force)"
    lines.append(f"worst period: min over {over} of int r f - (V_(n+1) - V_n), as a fraction of the "
                 "storage's scale (< 0: the storage gains energy over that period)")
    return "\n".join(lines)


def sampled_summary(profile: Profile, storage: str, alpha: Optional[float] = None) -> Optional[Dict[str, object]]:
    """One-line summary of the held-force sampled check for reports (None for V1/V3).

    Parameters
    ----------
    profile : Profile
        The profile held over each period.
    storage : str
        ``v2``, ``v4``, ``v3-held`` or ``v3`` (the profile's own b; None without a ``b`` column);
        any other storage (and a one-sample profile) gives None.
    alpha : float, optional
        alpha of V2 [1/s]; default the profile's own (:func:`vicopt.conditions.profile_alpha`).

    Returns
    -------
    dict or None
        ``holds``, ``min_margin`` [-] (worst period over all axes), ``t_min_s`` [s], ``axis``,
        ``violations`` (periods failing, all axes), ``storage_violations``, ``reason`` (the first
        axis on which the storage does not exist, ``"axis: why"``, or None).
    """
    if storage not in SAMPLED_CHECKS or profile.n_samples < 2:
        return None
    if storage == PROFILE_B_STORAGE and any("b" not in ax.extra for ax in profile.axes.values()):
        return None
    cert = check_sampled(profile, storage, alpha=alpha)
    worst = min(cert.axes, key=lambda a: a.min_margin)
    return {"holds": cert.holds, "min_margin": worst.min_margin, "t_min_s": worst.t_min, "axis": worst.axis,
            "violations": sum(a.n_violations for a in cert.axes),
            "storage_violations": sum(a.n_storage_violations for a in cert.axes),
            "reason": next((f"{a.axis}: {a.reason}" for a in cert.axes if a.reason), None)}


def summary_text(summary: Optional[Dict[str, object]]) -> str:
    """``HOLDS``/``FAILS`` with the worst period, for one report line or table cell."""
    if summary is None:
        return "n/a"
    text = (f"{'HOLDS' if summary['holds'] else 'FAILS'}, worst period {summary['min_margin']:.3g} "
            f"at {summary['t_min_s']:.3f} s ({summary['axis']}), {summary['violations']} periods failing")
    if summary.get("reason"):
        text += f"; the storage does not apply on {summary['reason']}"
    return text
