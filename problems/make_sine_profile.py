"""Write the desired profile CSV of ``problems/sine_24s.yaml``: a sinusoidal stiffness.

    python problems/make_sine_profile.py [--rate 100] [-o problems/sine_24s.csv]

Columns: ``t`` [s], ``k`` [N/m], ``d`` [N s/m], sampled at ``--rate`` Hz over 24 s:

    k(t) = 105 - 95 cos(2 pi t / 4 s)      between 10 and 200 N/m, period 4 s, k(0) = 10
    d(t) = 8 + 0.18 k(t)                   affine in k: 9.8 N s/m at 10 N/m, 44 N s/m at 200 N/m

(for m = 5 kg the damping ratio d / (2 sqrt(k m)) is 0.69 at the bottom, 0.70 at the top). The
shipped file is written at 100 Hz and read with ``interpolation: linear``; on the 1 kHz grid the
interpolation error of k is below h^2 / 8 max|k''| = 3e-3 N/m (h = 10 ms). ``--rate 1000`` writes
one row per controller sample (24,001 rows), as ``benchmarks/problem_load.py`` does.

Values are written with 17 significant digits (they read back exactly), so the interpolated d
stays affine in k to rounding and the designer couples d to k (``coupled: d affine in k``). With
12 digits the pairs were 3e-12 off the line, beyond the designer's 1e-12 collinearity test, and
the damping became a free decision variable (twice the variables, about 3 x the solve time).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

DURATION_S, PERIOD_S, K_LO, K_HI = 24.0, 4.0, 10.0, 200.0
D_OFFSET, D_SLOPE = 8.0, 0.18


def sine_profile(rate_hz: float) -> np.ndarray:
    """Rows (t, k, d) at ``rate_hz`` over [0, 24 s], both ends included."""
    n = int(round(DURATION_S * rate_hz))
    t = np.arange(n + 1) / rate_hz
    k = 0.5 * (K_HI + K_LO) - 0.5 * (K_HI - K_LO) * np.cos(2.0 * np.pi * t / PERIOD_S)
    return np.column_stack([t, k, D_OFFSET + D_SLOPE * k])


def write(path: Path, rate_hz: float) -> None:
    np.savetxt(path, sine_profile(rate_hz), delimiter=",", header="t,k,d", comments="", fmt="%.17g")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=100.0, help="rows per second [Hz]")
    ap.add_argument("-o", "--output", type=Path, default=Path(__file__).with_name("sine_24s.csv"))
    args = ap.parse_args()
    write(args.output, args.rate)


if __name__ == "__main__":
    main()
