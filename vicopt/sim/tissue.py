"""Environments along one axis: a layered needle-insertion phantom and a spring-damper wall.

Both act along a unit direction u (the insertion direction, or the wall's inward normal) with
the depth s = (p_tip - p_surface) . u [m] (s < 0: outside) and its rate sdot [m/s]. The force
returned, F [N], is the force the robot applies to the environment along u (the paper's f_ext of
(1)-(2) is F u); the environment pushes back on the robot with -F u.

Needle phantom (in the style of Okamura, Simone and O'Leary, "Force modeling for needle
insertion into soft tissue", IEEE TBME 51(10), 2004): f = f_stiffness + f_friction + f_cutting.
Layers i = 1..L span [top_i, bot_i) below the surface. The discrete state is
(s_cut [m], mode, layer): the deepest point cut so far, whether the tip is deforming the top of
the next layer (mode 0, s_cut = top of that layer) or cutting inside it (mode 1), and the layer
index (0-based).

- mode 0, elastic (before puncture): F_tip = k_i max(0, s - s_cut), the tissue surface is pushed
  in; when F_tip reaches the puncture force Fp_i the layer is punctured: mode 1, s_cut = s (the
  stored elastic energy Fp_i^2 / (2 k_i) is released into the tissue, the force drops).
- mode 1, cutting: F_tip = fc_i clip(sdot / dv, 0, 1) while the tip is at the cut front
  (s >= s_cut - 1e-5 m) and advancing; s_cut follows the tip; reaching bot_i loads the next
  layer's top (mode 0).
- friction along the shaft, a smooth Karnopp-like law: F_fric = (sum_i c_i l_i) sdot /
  sqrt(sdot^2 + dv^2), l_i the inserted length in layer i (up to min(s, s_cut)) [m], c_i [N/m].

Every term either stores energy in a spring that only releases it to the tissue (puncture) or
opposes the motion, so the phantom is passive: integral of F sdot dt >= -(stored elastic energy).

Wall: F = max(0, k_w s + b_w sdot) for s > 0, else 0 (unilateral Kelvin-Voigt contact; the max
stops the damper from pulling), passive.

The state update runs first, at the state where the force is evaluated (once per integration
sub-step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Sequence

import casadi as ca

#: The cutting force acts while the tip is within this distance of the cut front [m].
CUT_FRONT_TOL = 1e-5
#: Depth given to the bottom of the last layer (it extends "to infinity") [m].
LAST_BOTTOM = 10.0


@dataclass(frozen=True)
class LayerParams:
    """One tissue layer (SI units)."""

    name: str
    thickness: float          # [m]
    stiffness: float          # pre-puncture stiffness k_i [N/m]
    puncture_force: float     # Fp_i [N]
    cutting_force: float      # fc_i [N]
    friction: float           # c_i, friction per inserted length [N/m]


def layer_bounds(layers: Sequence[LayerParams]) -> List[tuple]:
    """(top, bottom) depth of each layer [m]; the last layer extends to :data:`LAST_BOTTOM`."""
    out, top = [], 0.0
    for i, lay in enumerate(layers):
        bot = top + lay.thickness if i + 1 < len(layers) else LAST_BOTTOM
        out.append((top, bot))
        top += lay.thickness
    return out


def _select(index, values):
    """sum_i (index == i) values[i] (SX)."""
    out = 0
    for i, v in enumerate(values):
        out = out + ca.if_else(index == i, v, 0)
    return out


def needle(s, sdot, state, lay, dv):
    """Update the phantom state and return the force (SX).

    Parameters
    ----------
    s, sdot : SX
        Depth [m] and its rate [m/s].
    state : SX (3,)
        (s_cut [m], mode, layer).
    lay : dict of lists of SX
        ``top``, ``bot`` [m], ``k`` [N/m], ``fp``, ``fc`` [N], ``c`` [N/m], one entry per layer.
    dv : SX
        Velocity scale of the cutting and friction laws [m/s].

    Returns
    -------
    F : SX
        Force of the robot on the tissue along u [N].
    state_next : SX (3,)
    """
    s_cut, mode, layer = state[0], state[1], state[2]
    nlay = len(lay["top"])
    k = _select(layer, lay["k"])
    fp = _select(layer, lay["fp"])
    bot = _select(layer, lay["bot"])
    # mode 0: puncture when the elastic force reaches fp
    punct = ca.logic_and(s > s_cut, k * (s - s_cut) >= fp)
    # mode 1: reach the bottom -> next layer's top, else follow the tip
    at_bot = ca.logic_and(s >= bot, layer < nlay - 1)
    mode_n = ca.if_else(mode < 0.5, ca.if_else(punct, 1, 0), ca.if_else(at_bot, 0, 1))
    layer_n = ca.if_else(ca.logic_and(mode > 0.5, at_bot), layer + 1, layer)
    s_cut_n = ca.if_else(mode < 0.5, ca.if_else(punct, s, s_cut),
                         ca.if_else(at_bot, bot, ca.fmax(s_cut, ca.fmin(s, bot))))
    k_n = _select(layer_n, lay["k"])
    fc_n = _select(layer_n, lay["fc"])
    elastic = k_n * ca.fmax(0, s - s_cut_n)
    front = ca.if_else(s >= s_cut_n - CUT_FRONT_TOL, 1, 0)
    cutting = fc_n * front * ca.fmin(1, ca.fmax(0, sdot / dv))
    f_tip = ca.if_else(mode_n < 0.5, elastic, cutting)
    reach = ca.fmin(s, s_cut_n)
    length = 0
    for i in range(nlay):
        length = length + lay["c"][i] * ca.fmax(0, ca.fmin(reach, lay["bot"][i]) - lay["top"][i])
    f_fric = length * sdot / ca.sqrt(sdot * sdot + dv * dv)
    return f_tip + f_fric, ca.vertcat(s_cut_n, mode_n, layer_n)


def wall(s, sdot, k_w, b_w):
    """Unilateral spring-damper wall force [N] (SX); zero out of contact and never pulling.

    Parameters
    ----------
    s : SX
        Penetration into the wall [m] (> 0 in contact).
    sdot : SX
        Penetration rate [m/s].
    k_w : SX or float
        Wall stiffness [N/m].
    b_w : SX or float
        Wall damping [N s/m].

    Returns
    -------
    SX
        max(0, k_w s + b_w sdot) for s > 0, else 0.
    """
    return ca.if_else(s > 0, ca.fmax(0, k_w * s + b_w * sdot), 0)
