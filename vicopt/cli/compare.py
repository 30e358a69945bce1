"""``vicopt compare PROBLEM.yaml -o OUTDIR``: desired profile, online filters and offline designs
side by side.

Rows: the raw desired profile, filter (19) (V2), filter (36) (V4), the smooth V4 filter, the
offline V4 design, (unless ``--no-v3``) the offline V3 design, and the energy-tank baseline
(Ferraguti et al. 2013, :mod:`vicopt.baselines.tank`). Columns: ISE
(:func:`vicopt.metrics.ise`), time to 90 % of each desired step (:func:`vicopt.metrics.step_times`),
the minimum relative margin under each storage V1..V4 (:func:`vicopt.conditions.check`, V2 with
each profile's own alpha) and compute time. Written to OUTDIR as ``compare.md``,
``compare.csv``, ``stiffness.png`` (k(t), d(t)), ``margins.png`` (relative margins of (30) and
(13) over time) and the offline profiles (``offline_v4.csv``, ``offline_v3.csv``).

Closed loop (1-D, :func:`vicopt.sim.loop1d.simulate_1d`, each axis on its own, no external force, the
paper's reference p_r = 10 sin(0.1 t) m of Section IV-A): every profile is replayed and the
columns ``cl_v4_balance_min_J`` (min over t of -(V4(t) - V4(0)), paper (14) with f_ext = 0) and
``cl_v4_drawdown_J`` (largest rise of V4 between any two times) give what the certificate
means in closed loop. The tank is state-dependent, so it exists only in closed loop: its row's
profile is the stiffness it applied in that run, and ``tank_blocked_fraction`` says how often
it blocked the variation (``--tank-energy``, ``--tank-threshold``).
"""

from __future__ import annotations

import csv
import io
import math
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Dict, List

from ..conditions import STORAGES, check
from ..metrics import ise, step_times
from ..profile import AxisProfile, Profile

NAME = "compare"
HELP = "compare the desired profile, the online filters and the offline designs (table and plots)"
ORDER = 35


def add_arguments(p) -> None:
    p.add_argument("problem", help="problem file (YAML)")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--no-v3", action="store_true", help="skip the offline V3 design")
    p.add_argument("--tank-energy", type=float, default=1.0, help="tank baseline: initial energy T(0) [J] (default 1)")
    p.add_argument("--tank-threshold", type=float, default=0.01,
                   help="tank baseline: energy below which the variation is blocked [J] (default 0.01)")


def _row(label: str, prof: Profile, desired: Profile, seconds: float) -> Dict[str, object]:
    row: Dict[str, object] = {"method": label, "ise_s": ise(prof, desired)}
    steps = step_times(prof, desired)
    row["t90_s"] = "; ".join(f"{s.axis}@{s.t_switch:g}s: " + ("n/a" if math.isnan(s.time) else f"{s.time:.3f}")
                             for s in steps)
    for st in STORAGES:
        cert = check(prof, st)
        mins = cert.min_relative()
        row[f"min_rel_{st}"] = min(mins.values()) if mins else float("nan")
        row[f"holds_{st}"] = cert.holds
    row["compute_s"] = seconds
    return row


def _markdown(rows: List[Dict[str, object]], title: str) -> str:
    head = (["method", "ISE [s]", "time to 90 % [s]"] + [f"min rel. {s.upper()}" for s in STORAGES]
            + ["compute [s]", "1-D V4 balance min [J]", "1-D V4 drawdown [J]", "tank blocked",
               "1-D tank H+T drawdown [J]"])
    lines = [f"# {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r["method"]), f"{r['ise_s']:.4g}", str(r["t90_s"])]
        for s in STORAGES:
            cells.append(f"{r[f'min_rel_{s}']:.3g} {'ok' if r[f'holds_{s}'] else 'FAIL'}")
        cells.append(f"{r['compute_s']:.3f}")
        cells.append(f"{r['cl_v4_balance_min_J']:.3g}")
        cells.append(f"{r['cl_v4_drawdown_J']:.3g}")
        tb = r["tank_blocked_fraction"]
        cells.append(f"{tb:.1%}" if tb != "" else "")
        own = r["cl_tank_storage_drawdown_J"]
        cells.append(f"{own:.3g}" if own != "" else "")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "min rel.: smallest margin / scale of the storage's conditions over all samples and axes "
              "(>= -1e-6 holds; V2 with each profile's own alpha). ISE: int ((kbar - k)/span)^2 dt.",
              "1-D columns: each axis replayed in the 1-D impedance simulation (no external force, "
              "p_r = 10 sin(0.1 t) m); balance min = min over t of -(V4(t) - V4(0)) >= 0 when passive, "
              "drawdown = largest rise of V4. The tank row is the stiffness the tank applied in that run "
              "(it certifies robot + tank, H + T with H = m edot^2/2 + k_min e^2/2, not V4: see its last column)."]
    return "\n".join(lines) + "\n"


def _csv(rows: List[Dict[str, object]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def _closed_loop(problem, profile: Profile = None, tank_params=None):
    """Replay a profile (or run the tank) per axis in the 1-D simulation.

    Returns the applied profile and the closed-loop figures (V4 balance, drawdown, tank blocking).
    """
    from ..sim.loop1d import paper_reference, simulate_1d
    from ..baselines.tank import make_tank

    axes, bal, draw, blocked, own = {}, [], [], [], []
    for name in problem.axes:
        if tank_params is None:
            run = simulate_1d(problem, name, profile=profile, reference=paper_reference())
        else:
            tank = make_tank(problem, name, tank_params)
            run = simulate_1d(problem, name, stepper=tank, reference=paper_reference())
            blocked.append(tank.counters()["tank_blocked_fraction"])
            own.append(run.storages["tank"].max_drawdown)  # robot + tank, H + T: what the tank certifies
        axes[name] = AxisProfile(k=run.k, d=run.d, mass=run.mass)
        bal.append(run.storages["v4"].min_balance)
        draw.append(run.storages["v4"].max_drawdown)
    applied = Profile(t=problem.times(), axes=axes, meta={"method": "tank" if tank_params else "replay"})
    figures = {"cl_v4_balance_min_J": min(bal), "cl_v4_drawdown_J": max(draw),
               "tank_blocked_fraction": max(blocked) if blocked else "",
               "cl_tank_storage_drawdown_J": max(own) if own else ""}
    return applied, figures


def _plot_margins(profiles: Dict[str, Profile], path: Path) -> None:
    import matplotlib.pyplot as plt
    import numpy as np

    from ..reports.plots import _save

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
    _save(fig, path)


def run(args) -> int:
    from ..designer import design, resolve
    from ..errors import SolveError
    from ..filters import filter_problem
    from ..reports.plots import plot_stiffness
    from ..problem import load_problem
    from ..profile_io import profile_to_csv_text
    from ..baselines.tank import TankParams

    tank_params = TankParams(initial_energy=args.tank_energy, threshold=args.tank_threshold)
    problem = load_problem(args.problem)
    desired = problem.desired_profile()
    profiles: Dict[str, Profile] = {}
    times: Dict[str, float] = {"desired (raw)": 0.0}
    profiles["desired (raw)"] = desired
    for method, label in (("v2", "filter (19) V2"), ("v4", "filter (36) V4"), ("v4-smooth", "smooth V4 filter")):
        t0 = time.perf_counter()
        profiles[label] = filter_problem(problem, method)
        times[label] = time.perf_counter() - t0
    offline = {}
    for storage in ("v4",) if args.no_v3 else ("v4", "v3"):
        t0 = time.perf_counter()
        res = design(problem, resolve(problem, {"storage": storage, "objective": "track"}))
        label = f"offline {storage.upper()}"
        if not res.success:
            if not (res.certificate.holds and res.status.startswith("not converged")):
                raise SolveError(f"offline {storage} design: {res.status}; nothing written")
            label += " (not converged)"  # certified iterate, not proven optimal
        profiles[label] = res.profile
        times[label] = time.perf_counter() - t0
        offline[storage] = res.profile
    rows = []
    for label, prof in profiles.items():
        row = _row(label, prof, desired, times[label])
        row.update(_closed_loop(problem, profile=prof)[1])
        rows.append(row)
    t0 = time.perf_counter()
    tank_profile, tank_figures = _closed_loop(problem, tank_params=tank_params)
    row = _row("energy tank", tank_profile, desired, time.perf_counter() - t0)
    row.update(tank_figures)
    rows.append(row)
    profiles["energy tank"] = tank_profile
    md = _markdown(rows, f"vicopt compare: {problem.name}")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".compare.", dir=out))
    try:
        (tmp / "compare.md").write_text(md)
        (tmp / "compare.csv").write_text(_csv(rows))
        for storage, prof in offline.items():
            (tmp / f"offline_{storage}.csv").write_text(profile_to_csv_text(prof))
        plot_stiffness({k: v for k, v in profiles.items() if k != "desired (raw)"}, desired, tmp / "stiffness.png")
        _plot_margins({k: v for k, v in profiles.items() if k != "desired (raw)"}, tmp / "margins.png")
        for f in tmp.iterdir():
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(md, end="")
    print(f"wrote {out}/compare.md, compare.csv, stiffness.png, margins.png, "
          + ", ".join(f"offline_{s}.csv" for s in offline))
    return 0
