"""Closed-loop passivity and performance figures of a :class:`~vicopt.sim.run.SimResult`.

Storage balance (docs/conditions-and-filters.md §2, paper (14)): per translation axis, with e = p_r - p [m],
edot = pdot_r - pdot [m/s] (the exact simulated states at t_n), the applied k_n, d_n, the
force f of the robot on the environment [N] and the storage V (v1, v2 or v4 from
:mod:`vicopt.storage`; ddot of V4 by the checker's :func:`~vicopt.conditions.held_rate`), the
balance is

    B(t_n) = int_0^t_n r f dtau - (V(t_n) - V(0)),   r = edot + (b/m) e,

summed over x, y, z, with b = d (V4), alpha m (V2) or 0 (V1), b held over each period. The
supply is integrated at the integrator's sub-steps (the step's ``work_v``, ``work_e``,
:mod:`vicopt.sim.robot`); ``storage_balance_samples_*`` is the same balance with the supply by
the trapezoidal rule on the samples f_n (:func:`vicopt.storage.storage_balance`), which is what
:mod:`vicopt.audit` computes from a log. A passive closed loop keeps B >= 0 up to the integration and
zero-order-hold error; ``storage_max`` (the largest V) is its scale. ``storage_balance_ok`` says
B_min >= -BALANCE_RTOL storage_max (the allowance for that error: the shipped problems' certified
runs measure -1.4e-8 of V_max at 2 sub-steps and -1.2e-5 converged, docs/simulation.md).
"""

from __future__ import annotations

from typing import Dict, List, Mapping, Optional

import numpy as np

from .. import storage as stg
from ..conditions import check, held_rate
from ..sampled import HELD_CERTIFICATE, sampled_summary
from .robot import STATE
from .run import SimResult
from .scenario import Scenario

#: Integration/zero-order-hold allowance of the balance, relative to storage_max (shared with audit).
BALANCE_RTOL = stg.BALANCE_RTOL


def storage_series(res: SimResult, storage: str, alpha: float) -> Dict[str, np.ndarray]:
    """V(t) [J], supplied power r f [W] and the balances [J] of a run (summed over the axes x, y, z).

    ``balance``: the supply int r f dt integrated at the integrator's sub-steps (the step's
    ``work_v``, ``work_e`` outputs, :mod:`vicopt.sim.robot`: the same quadrature as the dynamics),
    so that it is exact for the simulated trajectory; ``balance_samples``: the supply by the
    trapezoidal rule on the controller samples (what :mod:`vicopt.audit` computes from a log,
    which only has the samples). Their difference is the quadrature error of the samples' rule
    (it is largest where the force changes fast inside a period: contact onsets, punctures).

    Parameters
    ----------
    res : SimResult
        The run: reference and tool positions [m] and velocities [m/s], force on the environment
        [N], applied k [N/m] and d [N s/m], the sub-step work outputs.
    storage : {"v1", "v2", "v4"}
        Storage function (paper (3), (10), (28)); V4 uses the damping rate of
        :func:`vicopt.conditions.held_rate`.
    alpha : float
        alpha of V2 [1/s].

    Returns
    -------
    dict of str to ndarray, shape (N + 1,)
        ``V`` [J], ``power`` [W], ``balance`` and ``balance_samples`` = int r f dt - (V - V(0)) [J].
    """
    e = res.p_ref - res.out("p")
    ed = res.v_ref - res.out("v")
    f = res.out("f")[:, 0:3]
    dt = float(res.t[1] - res.t[0])
    V = np.zeros(len(res.t))
    r = np.zeros_like(e)
    inc = np.zeros(len(res.t) - 1)
    wv, we = res.out("work_v")[:-1], res.out("work_e")[:-1]   # period n = [t_n, t_n+1)
    for i in range(3):
        m, k, d = float(res.masses[i]), res.k[:, i], res.d[:, i]
        V += stg.storage_value(storage, e[:, i], ed[:, i], k, d, m, alpha, held_rate(d, dt))
        b = stg.port_b(storage, d, m, alpha)
        r[:, i] = stg.port_variable(e[:, i], ed[:, i], b, m)
        inc += wv[:, i] + (b[:-1] / m) * we[:, i]             # b held over the period
    work = np.concatenate(([0.0], np.cumsum(inc)))
    B = work - (V - V[0])
    return {"V": V, "power": (r * f).sum(axis=1), "balance": B,
            "balance_samples": stg.storage_balance(res.t, r, f, V)}


def tank_storage_series(res: SimResult) -> Dict[str, np.ndarray]:
    """The tank's own storage W = sum over x, y, z of H + T and its balance (energy-tank runs).

    H = m edot^2 / 2 + k_min e^2 / 2 per axis, T the tank energy at t_n (:mod:`vicopt.baselines.tank`);
    robot plus tank is passive from f to edot with storage H + T, so the balance is
    B_T(t) = int_0^t edot f dtau - (W(t) - W(0)) [J] (trapezoidal rule).
    """
    e = res.p_ref - res.out("p")
    ed = res.v_ref - res.out("v")
    f = res.out("f")[:, 0:3]
    T = np.asarray(res.meta["tank_T"])
    W = T.sum(axis=1).copy()
    for i in range(3):
        W += 0.5 * float(res.masses[i]) * ed[:, i] ** 2 + 0.5 * float(res.meta["tank_k_min"][i]) * e[:, i] ** 2
    B = stg.storage_balance(res.t, ed, f, W)
    return {"W": W, "balance": B, "T": T}


def tank_summary(res: SimResult) -> Dict[str, object]:
    """Blocking statistics, energies and the H + T balance of an energy-tank run."""
    ser = tank_storage_series(res)
    B, W = ser["balance"], ser["W"]
    cnt = res.meta["tank_counters"]
    i_min = int(np.argmin(B))
    return {
        "tank_blocked_fraction": float(max(c["tank_blocked_fraction"] for c in cnt)),
        "tank_blocked_time_s": float(max(c["tank_blocked_time_s"] for c in cnt)),
        "tank_block_events": int(sum(c["tank_block_events"] for c in cnt)),
        "tank_longest_block_s": float(max(c["tank_longest_block_s"] for c in cnt)),
        "tank_energy_min_j": float(min(c["tank_energy_min_J"] for c in cnt)),
        "tank_energy_final_j": float(sum(c["tank_energy_final_J"] for c in cnt)),
        "tank_stored_j": float(sum(c["tank_stored_J"] for c in cnt)),
        "tank_spent_j": float(sum(c["tank_spent_J"] for c in cnt)),
        "tank_clipped_j": float(sum(c["tank_clipped_J"] for c in cnt)),
        "tank_k_min_n_per_m": [float(k) for k in res.meta["tank_k_min"]],
        "tank_per_axis": {a: {k: float(v) for k, v in c.items()} for a, c in zip(("x", "y", "z"), cnt, strict=True)},
        "tank_storage": "H + T (robot with k_min, plus tank)",
        "tank_storage_balance_min": float(B[i_min]),
        "tank_storage_balance_min_t_s": float(res.t[i_min]),
        "tank_storage_max": float(W.max()),
        "tank_storage_balance_ok": bool(B[i_min] >= -BALANCE_RTOL * max(float(W.max()), 0.0)),
    }


def punctures(res: SimResult, sc: Scenario) -> List[Dict[str, object]]:
    """Times at which the needle punctured each layer (mode 0 -> 1)."""
    mode = res.X[:, STATE.index("mode")]
    layer = res.X[:, STATE.index("layer")]
    out = []
    for n in np.nonzero((mode[1:] > 0.5) & (mode[:-1] < 0.5))[0]:
        li = int(round(layer[n + 1]))
        out.append({"layer": sc.layers[li].name if li < len(sc.layers) else str(li), "t_s": float(res.t[n + 1])})
    return out


def profile_sampled(profile, storage: str, alpha: float) -> Optional[Dict[str, object]]:
    """The sampled (held) verdict of an applied profile, with the storage that certifies it held.

    As ``vicopt compare`` and ``vicopt solve`` do: a V2 profile is checked held by V2 itself (with
    the problem's alpha), a V4 profile by the held V3 storage
    (:data:`vicopt.sampled.HELD_CERTIFICATE`, docs/sampled.md), not by V4's own storage, which fails
    held for any profile whose damping varies. None for V1 (no sampled form).

    Parameters
    ----------
    profile : Profile
        The applied profile (k [N/m], d [N s/m] held over each period).
    storage : {"v1", "v2", "v4"}
        The storage of the run's balance.
    alpha : float
        alpha of V2 [1/s] (used for V2 only).

    Returns
    -------
    dict or None
        :func:`vicopt.sampled.sampled_summary` with ``storage`` (the storage checked) added.
    """
    held = HELD_CERTIFICATE.get(storage)
    if held is None:
        return None
    summ = sampled_summary(profile, held, alpha=alpha if held == "v2" else None)
    return None if summ is None else {"storage": held, **summ}


def summarize(res: SimResult, sc: Scenario, storage: str) -> Dict[str, object]:
    """The figures of ``report.json`` for one run.

    Parameters
    ----------
    res : SimResult
        The run.
    sc : Scenario
        The scenario it ran (problem, layers, alpha).
    storage : {"v1", "v2", "v4"}
        Storage function of the balance and of the profile's certificate.

    Returns
    -------
    dict
        Timing, storage balance (min, where, final, max V) [J], tracking error [m], force [N],
        saturation count, punctures, the profile certificate and the sampled (held) verdict
        (:func:`profile_sampled`).
    """
    alpha = sc.problem.alpha()
    ser = storage_series(res, storage, alpha)
    B, V = ser["balance"], ser["V"]
    Bs = ser["balance_samples"]
    j_min = int(np.argmin(Bs))
    e = res.p_ref - res.out("p")
    f = res.out("f")[:, 0:3]
    n_sat = res.out("n_sat")[:, 0]
    i_min = int(np.argmin(B))
    cert = check(res.profile(), storage, alpha=alpha if storage == "v2" else None)
    worst = cert.min_relative()
    row = {
        "method": res.method,
        "trigger": res.trigger,
        "control_rate_hz": float(sc.problem.rate_hz),
        "duration_s": res.duration_s,
        "substeps": res.substeps,
        "hold": res.hold,
        "backend": res.backend,
        "wall_time_s": res.wall_time_s,
        "real_time_factor": res.real_time_factor,
        "storage": storage,
        "storage_balance_min": float(B[i_min]),
        "storage_balance_min_t_s": float(res.t[i_min]),
        "storage_balance_final": float(B[-1]),
        "storage_balance_samples_min": float(Bs[j_min]),
        "storage_balance_samples_min_t_s": float(res.t[j_min]),
        "storage_balance_samples_final": float(Bs[-1]),
        "storage_max": float(V.max()),
        "storage_balance_relative_min": float(B[i_min] / V.max()) if V.max() > 0 else 0.0,
        "storage_balance_ok": bool(B[i_min] >= -BALANCE_RTOL * max(float(V.max()), 0.0)),
        "max_tracking_error_m": float(np.linalg.norm(e, axis=1).max()),
        "max_orientation_error_rad": float(np.linalg.norm(res.out("e_rot"), axis=1).max()),
        "max_force_n": float(np.linalg.norm(f, axis=1).max()),
        "torque_saturation_count": int(n_sat.sum()),
        "torque_saturation_steps": int((n_sat > 0).sum()),
        "max_abs_torque_n_m": [float(x) for x in np.abs(res.out("tau")).max(axis=0)],
        "max_depth_m": float(res.out("depth").max()),
        "punctures": punctures(res, sc) if sc.env.type == "needle" else [],
        "profile_certificate_holds": bool(cert.holds),
        "profile_certificate_min_relative": {k: float(v) for k, v in worst.items()},
        "profile_sampled": profile_sampled(res.profile(), storage, alpha),
        "finite": bool(np.all(np.isfinite(res.X)) and np.all(np.isfinite(res.Y))),
        "payload_kg": float(sc.problem.robot.payload_kg) if sc.problem.robot is not None else 0.0,
    }
    if "tank_T" in res.meta:
        row.update(tank_summary(res))
    return row


def table(rows: List[Mapping[str, object]]) -> str:
    """A plain-text comparison table of several runs."""
    cols = [("method", "method", "{}"), ("trigger", "trigger", "{}"), ("RTF", "real_time_factor", "{:.0f}"),
            ("balance_min [J]", "storage_balance_min", "{:.3e}"), ("V_max [J]", "storage_max", "{:.3e}"),
            ("max err [mm]", "max_tracking_error_m", "{:.3f}"), ("max |f| [N]", "max_force_n", "{:.2f}"),
            ("sat", "torque_saturation_count", "{}"), ("balance ok", "storage_balance_ok", "{}"),
            ("certified", "profile_certificate_holds", "{}"), ("sampled", "profile_sampled", "{}")]
    if rows:
        cols[-2] = (f"{str(rows[0]['storage']).upper()} cert", "profile_certificate_holds", "{}")
        held = next((r["profile_sampled"]["storage"] for r in rows if r.get("profile_sampled")), None)
        if held is not None:  # the storage of the held verdict (v3-held for V4 runs)
            cols[-1] = (f"sampled {held}", "profile_sampled", "{}")
    if any("tank_blocked_fraction" in r for r in rows):
        cols += [("tank blocked", "tank_blocked_fraction", "{:.3f}"), ("blocks", "tank_block_events", "{}"),
                 ("T_min [J]", "tank_energy_min_j", "{:.2e}"),
                 ("H+T bal_min [J]", "tank_storage_balance_min", "{:.2e}")]
    cells = [[c[0] for c in cols]]
    for r in rows:
        line = []
        for _, key, fmt in cols:
            if key not in r:
                line.append("-")
                continue
            v = r[key]
            if key == "max_tracking_error_m":
                v = 1e3 * v
            if key == "profile_sampled":  # the zero-order-hold certificate (docs/sampled.md)
                v = "n/a" if v is None else f"{'ok' if v['holds'] else 'FAIL'} {v['min_margin']:.2g}"
            line.append(fmt.format(v))
        cells.append(line)
    widths = [max(len(row[j]) for row in cells) for j in range(len(cols))]
    return "\n".join("  ".join(row[j].rjust(widths[j]) for j in range(len(cols))) for row in cells)
