"""Every method on one problem in one table: the library behind ``vicopt compare``.

Rows: the raw desired profile, filter (19) (V2), filter (36) (V4), the smooth V4 filter, the
offline V4 design, (unless ``include_v3=False``) the offline V3 design, and the energy-tank
baseline (Ferraguti et al. 2013, :mod:`vicopt.baselines.tank`). Columns: ISE
(:func:`vicopt.metrics.ise`), time to 90 % of each desired step (:func:`vicopt.metrics.step_times`),
the minimum relative margin under each storage V1..V4 (:func:`vicopt.conditions.check`, V2 with
each profile's own alpha) and compute time.

Closed loop (1-D, :func:`vicopt.sim.loop1d.simulate_1d`, each axis on its own, driven as the
problem's ``loop1d`` section says (:func:`vicopt.sim.loop1d.loop_inputs`; without one the paper's
Section IV-A loop: p_r = 10 sin(0.1 t) m, no external force, no environment): every profile is
replayed and the columns ``cl_v4_balance_min_J`` (min over t of the storage balance (14),
int r f_ext - (V4(t) - V4(0)); with f_ext = 0 it is -(V4(t) - V4(0))) and ``cl_v4_drawdown_J``
(largest decrease of that balance between any two times) give what the certificate means in
closed loop. The tank is state-dependent, so it exists only in closed loop: its row's profile is
the stiffness it applied in that run, ``tank_blocked_fraction`` says how often it blocked the
variation, ``tank_energy_max_J`` and ``tank_clipped_J`` what T_max and the hard cap did
(settings: ``loop1d.tank``, :func:`vicopt.sim.loop1d.tank_settings`). The replay itself is
:func:`vicopt.sim.loop1d.closed_loop` (also the sweep task ``loop1d``).
"""

from __future__ import annotations

import csv
import io
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List

from ..conditions import STORAGES, check, profile_alpha
from ..sampled import PROFILE_B_STORAGE, SAMPLED_STORAGES, sampled_summary
from ..errors import SolveError
from ..metrics import MAX_LISTED, ise, step_time_summary, step_times
from ..problem import Problem
from ..profile import Profile
from ..sim.loop1d import closed_loop, loop_inputs, tank_settings

__all__ = ["Comparison", "closed_loop", "compare_problem", "csv_text", "markdown", "plot_margins", "table_row",
           "tank_settings", "v2_certificate"]


def v2_certificate(prof: Profile, desired: Profile):
    """V2 with the profile's own alpha (min d / max m); if that fails, with the problem's alpha
    (min of the desired damping / max m, the alpha filter (19) and the designer run with): V2 holds
    when some alpha satisfies (12) and (13). Returns the certificate that holds, else the first."""
    cert = check(prof, "v2")
    if not cert.holds:
        other = check(prof, "v2", alpha=profile_alpha(desired))
        if other.holds:
            return other
    return cert


def table_row(label: str, prof: Profile, desired: Profile, seconds: float) -> Dict[str, object]:
    """One row of the table: ISE, time to 90 % of each step, minimum relative margin per storage.

    Parameters
    ----------
    label : str
        The row's name (the method).
    prof, desired : Profile
        The row's profile and the desired one, on the same grid.
    seconds : float
        Compute time of the profile [s].

    Returns
    -------
    dict
        ``method``, ``ise_s`` [s], ``t90_s`` (text), ``min_rel_<storage>``, ``holds_<storage>``,
        ``sampled_min_<storage>``, ``sampled_holds_<storage>`` (the held check of each storage of
        SAMPLED_STORAGES, and of ``v3``, the held V3 storage on the profile's own b: NaN and ""
        for a profile without a ``b`` column), ``compute_s``.
    """
    row: Dict[str, object] = {"method": label, "ise_s": ise(prof, desired)}
    steps = step_time_summary(step_times(prof, desired))
    row["t90_s"] = steps.pop("text")  # one entry per switch up to MAX_LISTED per axis, a summary beyond
    row["t90_count"] = steps["t90_count"]
    row["t90_worst_s"] = _num(steps["t90_worst"])
    row["t90_median_s"] = _num(steps["t90_median"])
    row["t90_not_reached"] = steps["t90_not_reached"]
    for st in STORAGES:
        cert = v2_certificate(prof, desired) if st == "v2" else check(prof, st)
        mins = cert.min_relative()
        row[f"min_rel_{st}"] = min(mins.values()) if mins else float("nan")
        row[f"holds_{st}"] = cert.holds
    for st in SAMPLED_STORAGES:  # the held profile, as the controller applies it (docs/sampled.md)
        summ = sampled_summary(prof, st)
        row[f"sampled_min_{st}"] = summ["min_margin"]
        row[f"sampled_holds_{st}"] = summ["holds"]
    # a V3 profile (the offline V3 design) as held with its own b column (docs/sampled.md)
    own = sampled_summary(prof, PROFILE_B_STORAGE)
    row[f"sampled_min_{PROFILE_B_STORAGE}"] = float("nan") if own is None else own["min_margin"]
    row[f"sampled_holds_{PROFILE_B_STORAGE}"] = "" if own is None else own["holds"]
    row["compute_s"] = seconds
    return row


def _num(v):
    return float("nan") if v is None else v


def markdown(rows: List[Dict[str, object]], title: str,
             loop: str = "no external force, p_r = 10 sin(0.1 t) m", tank: str = "") -> str:
    """The rows (with their closed-loop figures) as a Markdown table.

    Parameters
    ----------
    rows : list of dict
        Table rows (:func:`table_row` plus the closed-loop figures).
    title : str
        Heading of the table.
    loop : str
        What drives the 1-D loop (:attr:`vicopt.sim.loop1d.LoopInputs.description`).
    tank : str
        The tank's settings (:meth:`vicopt.baselines.tank.TankParams.describe`); empty: not stated.

    Returns
    -------
    str
        The Markdown text, ending in a newline.
    """
    head = (["method", "ISE [s]", "time to 90 % [s]"] + [f"min rel. {s.upper()}" for s in STORAGES]
            + [f"sampled {s.upper()}" for s in SAMPLED_STORAGES] + ["sampled V3 (own b)"]
            + ["compute [s]", "1-D V4 balance min [J]", "1-D V4 drawdown [J]", "1-D v3-held drawdown [J]",
               "tank blocked",
               "1-D tank H+T drawdown [J]"])
    lines = [f"# {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r["method"]), f"{r['ise_s']:.4g}", str(r["t90_s"])]
        for s in STORAGES:
            cells.append(f"{r[f'min_rel_{s}']:.3g} {'ok' if r[f'holds_{s}'] else 'FAIL'}")
        for s in SAMPLED_STORAGES:
            cells.append(f"{r[f'sampled_min_{s}']:.3g} {'ok' if r[f'sampled_holds_{s}'] else 'FAIL'}")
        own = r.get(f"sampled_holds_{PROFILE_B_STORAGE}", "")
        cells.append("n/a" if own == "" else
                     f"{r[f'sampled_min_{PROFILE_B_STORAGE}']:.3g} {'ok' if own else 'FAIL'}")
        cells.append(f"{r['compute_s']:.3f}")
        cells.append(f"{r['cl_v4_balance_min_J']:.3g}")
        cells.append(f"{r['cl_v4_drawdown_J']:.3g}")
        hd = r.get("cl_held_drawdown_J", "")
        cells.append(f"{hd:.3g}" if hd != "" else "")
        tb = r["tank_blocked_fraction"]
        cells.append(f"{tb:.1%}" if tb != "" else "")
        own = r["cl_tank_storage_drawdown_J"]
        cells.append(f"{own:.3g}" if own != "" else "")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "min rel.: smallest margin / scale of the storage's conditions over all samples and axes "
              "(>= -1e-6 holds; V2 with each profile's own alpha, or the problem's where that one holds). "
              "ISE: int ((kbar - k)/span)^2 dt. Time to 90 %: per switch up to "
              f"{MAX_LISTED} switches per axis, else count, worst, median and switches not reached "
              "before the next one.",
              "sampled: the zero-order-hold certificate (vicopt check --sampled, docs/sampled.md), worst "
              "one-period margin over states and held forces as a fraction of the storage's scale; "
              "V3 (own b): the held V3 storage on the profile's own b column (vicopt check --storage v3 "
              "--sampled; the offline V3 design's, n/a for profiles without one).",
              f"1-D columns: each axis replayed in the 1-D impedance simulation ({loop}); balance min = "
              "min over t of int r f_ext - (V4(t) - V4(0)) >= 0 when passive, "
              "drawdown = its largest decrease (v3-held: the same for the held V3 storage that certifies "
              "V4-type profiles as held, docs/sampled.md). The tank row is the stiffness the tank applied in that run "
              "(it certifies robot + tank, H + T with H = m edot^2/2 + k_min e^2/2, not V4: see its last column)"
              + (f"; tank settings: {tank}." if tank else ".")]
    return "\n".join(lines) + "\n"


def csv_text(rows: List[Dict[str, object]]) -> str:
    """The rows as CSV text, one column per key of the first row."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def plot_margins(profiles: Dict[str, Profile], path: Path) -> None:
    """Relative margins of (30) (V4) and (13) (V2) over time, one curve per profile, to ``path``."""
    import numpy as np

    from .plots import plt, save_figure

    fig, axs = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for label, prof in profiles.items():
        for ax, st, cond in ((axs[0], "v4", "(30)"), (axs[1], "v2", "(13)")):
            rel = None
            for m in check(prof, st).margins:
                if m.condition == cond:
                    rel = m.relative if rel is None else np.minimum(rel, m.relative)
                    t = m.t
            if rel is not None:
                ax.plot(t, rel, label=label, lw=1)
    for ax, title in ((axs[0], "V4 condition (30), relative margin"), (axs[1], "V2 condition (13), relative margin")):
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
    axs[1].set_xlabel("t [s]")
    axs[0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


@dataclass
class Comparison:
    """What :func:`compare_problem` computed.

    Attributes
    ----------
    rows : list of dict
        One row per method (:func:`table_row` plus the closed-loop figures), table order.
    profiles : dict of str to Profile
        The profile of each row, by its label (the tank's: the stiffness it applied).
    offline : dict of str to Profile
        The offline designs by storage (``v4``, ``v3``).
    markdown : str
        The table as Markdown (:func:`markdown`).
    """

    rows: List[Dict[str, object]]
    profiles: Dict[str, Profile]
    offline: Dict[str, Profile]
    markdown: str


def compare_problem(problem: Problem, include_v3: bool = True, tank_params=None) -> Comparison:
    """Run every method on ``problem`` and tabulate them.

    Parameters
    ----------
    problem : Problem
        The problem (any axes).
    include_v3 : bool
        Also design under V3 (the slowest row).
    tank_params : TankParams, optional
        Energy-tank settings; default the problem's ``loop1d.tank`` (:func:`vicopt.sim.loop1d.tank_settings`: T(0) =
        1 J, threshold 0.01 J, no T_max without one).

    Returns
    -------
    Comparison

    Raises
    ------
    SolveError
        An offline design that failed without a certified iterate.
    """
    from ..designer import SolveStatus, design, resolve
    from ..filters import filter_problem

    if tank_params is None:
        tank_params = tank_settings(problem)
    desired = problem.desired_profile()
    profiles: Dict[str, Profile] = {}
    times: Dict[str, float] = {"desired (raw)": 0.0}
    profiles["desired (raw)"] = desired
    for method, label in (("v2", "filter (19) V2"), ("v4", "filter (36) V4"), ("v4-smooth", "smooth V4 filter")):
        t0 = time.perf_counter()
        profiles[label] = filter_problem(problem, method)
        times[label] = time.perf_counter() - t0
    offline: Dict[str, Profile] = {}
    for storage in ("v4", "v3") if include_v3 else ("v4",):
        t0 = time.perf_counter()
        res = design(problem, resolve(problem, {"storage": storage, "objective": "track"}))
        label = f"offline {storage.upper()}"
        if not res.success:
            raise SolveError(f"offline {storage} design: {res.summary}; nothing written")
        if res.status is SolveStatus.FILTER:
            label += " (filter output)"  # the optimiser did not beat the online filter
        elif res.status is SolveStatus.FEASIBLE:
            label += " (not converged)"  # a certified iterate, not proven optimal
        profiles[label] = res.profile
        times[label] = time.perf_counter() - t0
        offline[storage] = res.profile
    rows = []
    for label, prof in profiles.items():
        row = table_row(label, prof, desired, times[label])
        row.update(closed_loop(problem, profile=prof)[1])
        rows.append(row)
    t0 = time.perf_counter()
    tank_profile, tank_figures = closed_loop(problem, tank_params=tank_params)
    row = table_row("energy tank", tank_profile, desired, time.perf_counter() - t0)
    row.update(tank_figures)
    rows.append(row)
    profiles["energy tank"] = tank_profile
    return Comparison(rows=rows, profiles=profiles, offline=offline,
                      markdown=markdown(rows, f"vicopt compare: {problem.name}", loop_inputs(problem).description,
                                        tank_params.describe()))
