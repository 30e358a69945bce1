"""Coupled damping on a window: d as a function of k (the damping-ratio rule, or d affine in k
between the window's levels, the paper's (15)-(16)), and when an axis with explicit damping gets
free damping instead (docs/designer.md, "Damping modes").
"""

from __future__ import annotations

from typing import List, Optional, Tuple

import numpy as np

from ..problem import DesignOptions
from .transcription import DampingRule
from .windows import Window, samples_at

#: Relative tolerance of "the same level" and of collinearity in (k, d) (rounding, e.g. a
#: damping written as 1.0000000000000002 at a recurring level).
LEVEL_RTOL = 1e-12


def coupled_rule(damping_ratio: Optional[float], mass: float, kl: np.ndarray, dl: np.ndarray
                 ) -> Tuple[Optional[DampingRule], str]:
    """d as a function of k on one window, or (None, reason) where no such function exists.

    - damping given by ratio: d = 2 zeta sqrt(m k) (the desired damping's own rule);
    - explicit damping: d affine in k through the window's lowest and highest level (the
      paper's (15)-(16)), when every desired (k, d) pair of the window lies on that line to
      LEVEL_RTOL. Otherwise (a damping change at constant stiffness, levels not collinear)
      there is no coupling and the caller makes the window's damping free.

    Parameters
    ----------
    damping_ratio : float or None
        zeta [-] of the axis, None for explicit damping.
    mass : float
        m [kg].
    kl, dl : ndarray, shape (n,)
        Desired stiffness [N/m] and damping [N s/m] on the window.

    Returns
    -------
    rule : DampingRule or None
        The coupling, None where there is none.
    reason : str
        Why there is none ("" with a rule).
    """
    if damping_ratio is not None:
        return DampingRule(free=False, c=2.0 * damping_ratio * np.sqrt(mass),
                           label="coupled: d = 2 zeta sqrt(m k) (damping-ratio rule)"), ""
    k0, k1 = float(np.min(kl)), float(np.max(kl))
    dscale = max(float(np.max(np.abs(dl))), 1e-300)
    if k1 - k0 <= LEVEL_RTOL * max(abs(k1), 1e-300):
        if float(np.max(dl) - np.min(dl)) <= LEVEL_RTOL * dscale:
            return DampingRule(free=False, a=float(np.mean(dl)), label="coupled: d constant"), ""
        return None, "the damping changes where the stiffness does not"
    near0 = kl <= k0 + LEVEL_RTOL * max(abs(k0), 1e-300)
    near1 = kl >= k1 - LEVEL_RTOL * max(abs(k1), 1e-300)
    d0, d1 = float(np.mean(dl[near0])), float(np.mean(dl[near1]))
    s = (d1 - d0) / (k1 - k0)
    a = d0 - s * k0
    if float(np.max(np.abs(a + s * kl - dl))) > LEVEL_RTOL * dscale:
        return None, "the desired (k, d) pairs of the window are not collinear"
    return DampingRule(free=False, a=a, s=s, label="coupled: d affine in k between levels (paper (15)-(16))"), ""


def explicit_free_reason(damping_ratio: Optional[float], opts: DesignOptions, kbar: np.ndarray,
                         dbar: np.ndarray, windows: List[Window]) -> Optional[str]:
    """Why every window of an axis with explicit damping gets free damping, or None.

    Where one window of such an axis has no coupling (:func:`coupled_rule`: a damping change at
    constant stiffness, levels not collinear) its damping is free, and the windows with a
    coupling had d affine in k (the paper's (15)-(16)). The free windows then grew and merged with
    the coupled ones, often into one window over the whole axis, and that merged free window was
    what gave the good tracking: random suite seed 53, r53-046 ISE 0.0589 s with its coupled
    window apart, 0.00875 s with the whole axis free; r53-096 0.0390 / 0.0171 s, r47-036 0.0429 /
    0.0360 s. Free from the start, the windows reach that without the growth rounds (and without
    the cold solves of windows that are grown again). An axis whose windows all have a coupling
    keeps it (the paper's design); a damping ratio, or ``damping: free`` (every window free
    already), gives None.

    Parameters
    ----------
    damping_ratio : float or None
        zeta [-] of the axis, None for explicit damping.
    opts : DesignOptions
        Its ``damping`` mode.
    kbar, dbar : ndarray, shape (N + 1,)
        Desired stiffness [N/m] and damping [N s/m] of the axis.
    windows : list of Window
        The axis's windows.
    """
    if damping_ratio is not None or opts.damping == "free":
        return None
    for w in windows:
        kl, dl = samples_at(kbar, w.lo - 2, w.hi + 3), samples_at(dbar, w.lo - 2, w.hi + 3)
        rule, why = coupled_rule(None, 1.0, kl, dl)
        if rule is None:
            return f"explicit damping, and a window of this axis has no coupling: {why}"
    return None
