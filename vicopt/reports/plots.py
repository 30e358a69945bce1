"""Figures (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Optional

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ..profile import Profile
from ..profile_io import atomic_path


def save_figure(fig, path: str | Path) -> None:
    """Write ``fig`` as a PNG (120 dpi) through a temporary name and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; closed afterwards.
    path : str or Path
        Destination; it appears complete or not at all.
    """
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def finish_figure(fig, axes, path: str | Path, legend=None, fontsize: Optional[float] = None) -> None:
    """The common end of every figure: a light grid on each of ``axes``, a legend on ``legend``,
    tight layout, then :func:`save_figure`.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; closed afterwards.
    axes : Axes or array_like of Axes
        The axes that get a grid.
    path : str or Path
        Destination PNG.
    legend : Axes, optional
        The axes that gets the legend (none without it).
    fontsize : float, optional
        Legend font size [pt]; default matplotlib's.
    """
    for a in np.ravel(axes):
        a.grid(True, alpha=0.3)
    if legend is not None:
        legend.legend(loc="best", fontsize=fontsize)
    fig.tight_layout()
    save_figure(fig, path)


def plot_gamma(profiles: Mapping[str, Profile], desired: Profile, axis: str, path: str | Path,
               title: str = "") -> None:
    """gamma of each profile against gammabar on one axis (the paper's Fig. 1).

    Parameters
    ----------
    profiles : mapping of str to Profile
        Curves by label.
    desired : Profile
        The desired profile; gamma = (k - k_min) / (k_max - k_min) of its levels.
    axis : str
        Axis to draw.
    path : str or Path
        PNG file written.
    title : str
        Figure title (default: the axis).
    """
    des = desired.axes[axis].k
    lo, hi = float(des.min()), float(des.max())
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(desired.t, desired.gamma(axis, lo, hi), "--", color="0.6", label=r"$\bar\gamma$ (desired)")
    for label, prof in profiles.items():
        ax.plot(prof.t, prof.gamma(axis, lo, hi), label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\gamma$ = (k - k$_0$) / $\delta$k")
    ax.set_title(title or f"switching variable, axis {axis}")
    finish_figure(fig, ax, path, legend=ax)


def plot_stiffness(profiles: Mapping[str, Profile], desired: Profile, path: str | Path) -> None:
    """k(t) [N/m] and d(t) [N s/m] of each profile, one row per axis.

    Parameters
    ----------
    profiles : mapping of str to Profile
        Curves by label.
    desired : Profile
        Drawn dashed; its axes are the rows.
    path : str or Path
        PNG file written.
    """
    names = list(desired.axes)
    fig, axs = plt.subplots(len(names), 2, figsize=(11, 2.8 * len(names)), squeeze=False)
    for i, name in enumerate(names):
        axs[i, 0].plot(desired.t, desired.axes[name].k, "--", color="0.6", label="desired")
        axs[i, 1].plot(desired.t, desired.axes[name].d, "--", color="0.6", label="desired")
        for label, prof in profiles.items():
            axs[i, 0].plot(prof.t, prof.axes[name].k, label=label)
            axs[i, 1].plot(prof.t, prof.axes[name].d, label=label)
        axs[i, 0].set_ylabel(f"k_{name} [N/m]")
        axs[i, 1].set_ylabel(f"d_{name} [N s/m]")
    axs[-1, 0].set_xlabel("t [s]")
    axs[-1, 1].set_xlabel("t [s]")
    finish_figure(fig, axs, path, legend=axs[0, 0], fontsize=8)
