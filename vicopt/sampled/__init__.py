"""The sampled-data (zero-order-hold) certificate: passivity of the profile the controller applies.

A controller holds (k_n, d_n) over each period [t_n, t_{n+1}), so per axis the loop of paper (2),
m e'' + d e' + k e = f, is linear time-invariant inside every period. With x = (e, e') [m, m/s]:

    x' = A_n x + B f,   A_n = [[0, 1], [-k_n/m, -d_n/m]],   B = [0, 1/m]^T.

Storages at the samples are V_n(x) = 1/2 x^T P_n x [J] with P_n = [[p_n, b_n], [b_n, m]], the
storage family of paper (23) (V3); its port variable over period n is r = e' + (b_n/m) e [m/s]
(paper (20)):

- ``v4`` (28): b_n = d_n, p_n = k_n + d_n^2/m - ddot_n, ddot_n the central difference of d
  (held constant outside the run: :func:`vicopt.conditions.held_rate`), the storage that
  :mod:`vicopt.sim1d` records along its trajectories;
- ``v2`` (10): b_n = alpha m, p_n = k_n + alpha d_n.

Condition of period n (the force f held over the period, like the impedance):

    V_{n+1}(x_{n+1}) - V_n(x_n) <= int_{t_n}^{t_{n+1}} r f dt   for every x_n and f_n.

Both sides are exact quadratic forms in z = (e_n, e'_n, f_n); their difference is
z^T M_n z >= 0 with M_n = D_n - J_n (3 x 3), where

- D_n = 1/2 int_0^dt g(s)^T Q_n g(s) ds is the dissipation of V_n inside the period, with
  x(t_n + s) = g(s) z, g(s) = [exp(A_n s) | int_0^s exp(A_n u) du B], and
  Q_n = -(A_n^T P_n + P_n A_n) = [[2 b k/m, k + b d/m - p], [., 2 (d - b)]] (held values);
  because P_n B equals the port's row (b/m, 1), V_n changes inside the period by exactly
  int r f - 1/2 int x^T Q_n x, with no force term left over;
- J_n = 1/2 g(dt)^T (P_{n+1} - P_n) g(dt) is the change of storage at the sample.

Evaluating D_n and J_n separately (instead of subtracting storages of order m e'^2) keeps the
quadratic form accurate to rounding where it is of order dt^3 (the velocity direction) or
dt^5 (the force direction). exp(A_n s) and its integral are power series in A_n reduced to
span{I, A_n} by Cayley-Hamilton (A^2 = -(d/m) A - (k/m) I), summed to rounding (no scipy), and
the integral of D_n is an 8-node Gauss-Legendre rule (exact for the polynomial part up to degree
15; the remainder is below 1e-20 relative for |lambda| dt <= 1). A run of consecutive periods
with identical inputs (held levels) is computed once and its margin repeated
(:func:`period_margins`, bit-identical to computing every period).

Reported margin of period n: the smallest value of z^T M_n z / N_n(z) [-], with the scale
N_n(z) = 1/2 k_n e^2 + 1/2 m e'^2 + dt^2 f^2 / (2 m), i.e. the mechanical energy of the held loop
plus the kinetic energy of the velocity step dt f/m that the held force gives the mass in one
period (k_n floored at 1e-6 of the axis's largest max(k, d^2/m), or at m/dt^2 where k = d = 0
everywhere: :func:`energy_scale`). So the margin is the worst fraction of the
storage's scale that one period gains (< 0) or loses (> 0). A period holds when its margin is
>= -rtol * max(dt * max(d)/m, 1e-6): dt d/m is the order of the fraction a damped loop dissipates
per period, and 1e-6 rtol (1e-12 at the default rtol) the margins' own accuracy, which decides
where the damping is 0 (:func:`period_tolerance`). The storage itself must be positive
semi-definite: P_n >= 0 is V4's (29), k - ddot >= 0, and V2's c = k + alpha d - alpha^2 m >= 0
(implied by (12)); its margin is the smallest eigenvalue of P_n relative to diag(k_n, m), with the
tolerance rtol.

Limit dt -> 0 (docs/sampled.md): M_n / dt -> 1/2 Q_n(0) evaluated with the sample's rates, which
for V4 is 1/2 diag((30), 0) in x and for V2 is diag((13)/2, (12)) -- the sample certificate --
and the force row vanishes. Where V4 has no dissipation (the e' direction: d - b = 0) the sign is
decided by the next order, -dt (d_{n+1} - d_n)/2: V4 gains energy over every period in which
the damping rises. That is a property of V4 under a zero-order hold, measured in closed loop by
:mod:`vicopt.sim1d`, not an artefact of the check.

Modules: :mod:`.storages` (the storages by name and their P_n), :mod:`.forms` (the exact form
M_n of one period and the scale N_n), :mod:`.margins` (every period's margin, runs of identical
periods computed once), :mod:`.held` (the held V3 storage and its plan), :mod:`.certificate`
(the check of a profile and its report), :mod:`.torque` (the same check for a held torque).
"""

from __future__ import annotations

from .storages import (FORCES, HELD_CERTIFICATE, HELD_STORAGE, PROFILE_B_STORAGE, SAMPLED_CHECKS,
                       SAMPLED_STORAGES, storage_matrices)
from .forms import energy_scale, period_forms
from .margins import period_margins, storage_margins
from .held import (held_b_profile, held_b_refusal, held_bounds, HELD_EPS_LIMIT, held_epsilon, HELD_MARGIN,
                   HELD_OMEGA_FACTOR, held_plan_note, held_port, held_refusal, held_rise, HELD_RISE_CAP,
                   HELD_RISE_FACTOR, held_storage, held_storage_b)
from .certificate import (check_sampled, check_with, format_sampled, MARGIN_FLOOR, MarginsFunction,
                          period_tolerance, require_b_column, sampled_summary, SampledAxis,
                          SampledCertificate, summary_text)

__all__ = ['check_sampled', 'check_with', 'energy_scale', 'FORCES', 'format_sampled', 'held_b_profile',
           'held_b_refusal', 'held_bounds', 'HELD_CERTIFICATE', 'HELD_EPS_LIMIT', 'held_epsilon',
           'HELD_MARGIN', 'HELD_OMEGA_FACTOR', 'held_plan_note', 'held_port', 'held_refusal', 'held_rise',
           'HELD_RISE_CAP', 'HELD_RISE_FACTOR', 'HELD_STORAGE', 'held_storage', 'held_storage_b',
           'MARGIN_FLOOR', 'MarginsFunction', 'period_forms', 'period_margins', 'period_tolerance',
           'PROFILE_B_STORAGE', 'require_b_column', 'SAMPLED_CHECKS', 'SAMPLED_STORAGES', 'sampled_summary',
           'SampledAxis', 'SampledCertificate', 'storage_margins', 'storage_matrices', 'summary_text']
