"""Files of a closed-loop run for people: the plots and ``report.json`` of ``vicopt simulate``.

The figures themselves are computed in the closed-loop layer (:mod:`vicopt.sim.report`); this
module only draws and serialises them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import List, Mapping

import numpy as np

from ..sim.report import storage_series
from ..sim.run import SimResult
from ..sim.scenario import Scenario
from .plots import finish_figure, plt


def plot_runs(runs: Mapping[str, SimResult], sc: Scenario, storage: str, outdir: Path) -> List[str]:
    """Figures of simulated runs: depth.png, force.png, stiffness.png and storage_balance.png.

    Parameters
    ----------
    runs : mapping of str to SimResult
        Runs by label (one line each).
    sc : Scenario
        The scenario they ran: reference, layers, environment direction.
    storage : {"v1", "v2", "v4"}
        Storage function of the balance plot.
    outdir : Path
        Directory the PNGs are written into.

    Returns
    -------
    list of str
        The file names written.
    """
    alpha = sc.problem.alpha()
    u = np.asarray(sc.env.direction, float)
    names: List[str] = []

    def done(fig, axes, legend, name: str) -> None:
        finish_figure(fig, axes, outdir / name, legend=legend, fontsize=8)
        names.append(name)

    fig, (ax, ax_e) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    ax.plot(sc.t, 1e3 * sc.depth_ref, "--", color="0.5", label="reference")
    for label, r in runs.items():
        ax.plot(r.t, 1e3 * r.out("depth")[:, 0], label=label)
        ax_e.plot(r.t, 1e3 * ((r.p_ref - r.out("p")) @ u), label=label)
    top = 0.0
    for lay in sc.layers:
        ax.axhline(1e3 * top, color="0.85", lw=0.8)
        ax.text(sc.t[-1], 1e3 * (top + 0.5 * min(lay.thickness, 0.02)), lay.name, fontsize=7, ha="right", va="center")
        top += lay.thickness
    ax.set_ylabel("tool depth along u [mm]")
    ax_e.set_ylabel("e along u [mm]")
    ax_e.set_xlabel("t [s]")
    ax.invert_yaxis()
    done(fig, (ax, ax_e), ax, "depth.png")

    fig, ax = plt.subplots(figsize=(9, 3.6))
    for label, r in runs.items():
        ax.plot(r.t, r.out("f")[:, 0:3] @ u, label=label)
    ax.set_ylabel("force on the environment along u [N]")
    ax.set_xlabel("t [s]")
    done(fig, ax, ax, "force.png")

    fig, axs = plt.subplots(3, 1, figsize=(9, 8))
    desired = sc.problem.desired_profile()
    axs[0].plot(desired.t, desired.axes["z"].k, "--", color="0.6", label="desired (scheduled), z")
    first = []
    for label, r in runs.items():
        axs[0].plot(r.t, r.k[:, 2], label=f"{label}, z")
        axs[1].plot(r.t, r.d[:, 2], label=f"{label}, z")
        span = float(np.ptp(r.k[:, 2]))
        moved = np.nonzero(np.abs(r.k[:, 2] - r.k[0, 2]) > 1e-3 * span)[0] if span > 0 else []
        if len(moved):
            first.append(r.t[moved[0]])
    if first:  # zoom on the first stiffness change (the skin puncture of the needle scenario)
        t0 = min(first) - 0.1
        win = (sc.t >= t0) & (sc.t <= t0 + 0.5)
        axs[2].plot(desired.t[win], desired.axes["z"].k[win], "--", color="0.6", label="desired (scheduled)")
        for label, r in runs.items():
            axs[2].plot(r.t[win], r.k[win, 2], ".-", ms=2, label=label)
        axs[2].set_title("zoom on the first change", fontsize=9)
    axs[0].set_ylabel("k_z [N/m]")
    axs[1].set_ylabel("d_z [N s/m]")
    axs[2].set_ylabel("k_z [N/m]")
    axs[2].set_xlabel("t [s]")
    done(fig, axs, axs[0], "stiffness.png")

    fig, axs = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for label, r in runs.items():
        ser = storage_series(r, storage, alpha)
        axs[0].plot(r.t, ser["balance"], label=label)
        axs[1].plot(r.t, ser["V"], label=label)
    axs[0].axhline(0.0, color="k", lw=0.8)
    axs[0].set_ylabel(f"storage balance ({storage.upper()}) [J]")
    axs[1].set_ylabel(f"{storage.upper()}(t) [J]")
    axs[1].set_xlabel("t [s]")
    done(fig, axs, axs[0], "storage_balance.png")
    return names


def to_json(obj: object) -> str:
    """JSON text with non-finite floats written as null."""
    def clean(o):
        if isinstance(o, float):
            return o if math.isfinite(o) else None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o
    return json.dumps(clean(obj), indent=2) + "\n"
