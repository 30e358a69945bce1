"""Storage balance of the iiwa needle run against the number of integration sub-steps, the
control rate and what the controller holds over a period (docs/simulation.md, "What the balance
measures on the needle" and "Held torque, held impedance").

Run: .venv/bin/python benchmarks/needle_balance.py [--rates 500 1000] [--holds torque impedance]
     [--substeps 2 4 8 16 32 64] [--raw-rates]

Prints, per control rate, hold (``torque``: the joint torque of t_n held over the period, a real
sampled-data controller; ``impedance``: only k_n, d_n held, the law re-evaluated at every
sub-step, the model the sampled certificate covers) and sub-step count S, the minimum of the
balance with the supply integrated at the sub-steps (simulate's ``storage_balance_min``), where it
falls, relative to V_max, its distance to the S = 64 figure (the integration error at S, as far as
S = 64 has converged) and the minimum with the samples' trapezoidal rule (what an audit of a log
computes), for the offline V2 design, time-scheduled, storage V2 (the design's own alpha is the
problem's, d/m). The design is solved once per rate.

The first run compiles one step library per (S, hold): about 15 s for S = 2 and several minutes
for S = 64 (held impedance evaluates the controller at every sub-step, so its code is larger);
they are cached ($VICOPT_CACHE_DIR) for later runs.

``--raw-rates``: the raw levels (constant impedance until 9.85 s) at 500, 1000 and 2000 Hz with
held torque, minimum before 9.8 s (the earlier table of docs/simulation.md).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from vicopt.problem import load_problem
from vicopt.sim import simulate_problem
from vicopt.sim.report import storage_series
from vicopt.sim.session import _offline_profile

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "needle_insertion.yaml"


def _minimum(res, ser, key, before=None):
    B = ser[key] if before is None else ser[key][res.t < before]
    i = int(np.argmin(B))
    return float(B[i]), float(res.t[i])


def problem_at(rate: float):
    """The needle problem at another control rate (same file otherwise)."""
    if rate == 500:
        return load_problem(PROBLEM)
    d = yaml.safe_load(PROBLEM.read_text())
    d["rate_hz"] = rate
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "needle.yaml"
        path.write_text(yaml.safe_dump(d))
        return load_problem(path)


def substeps_table(rates, holds, substeps) -> None:
    print("offline V2 design, time-scheduled, storage v2")
    print(f"{'rate':>5} {'hold':>9} {'S':>3} {'B_min sub-steps [J]':>20} {'at t [s]':>9} {'/ V_max':>10} "
          f"{'B - B(S=64) [J]':>16} {'B_min samples [J]':>18} {'at t [s]':>9} {'V_max [J]':>10}", flush=True)
    for rate in rates:
        pb = problem_at(rate)
        t0 = time.perf_counter()
        prof, why, _ = _offline_profile(pb, "v2")
        if prof is None:
            raise SystemExit(why)
        print(f"  design at {rate} Hz: {time.perf_counter() - t0:.1f} s", flush=True)
        sim = None
        for hold in holds:
            rows = []
            for S in substeps:
                out = simulate_problem(pb, profile=prof, storage="v2", substeps=S, hold=hold, simulator=sim)
                sim = out.simulator
                res = out.runs["csv"]
                ser = storage_series(res, "v2", pb.alpha())
                rows.append((S, _minimum(res, ser, "balance"), _minimum(res, ser, "balance_samples"),
                             float(ser["V"].max())))
            ref = rows[-1][1][0] if rows[-1][0] == 64 else float("nan")
            for S, (b, tb), (bs, ts), vmax in rows:
                print(f"{rate:>5} {hold:>9} {S:>3} {b:>20.4e} {tb:>9.3f} {b / vmax:>10.3e} {b - ref:>16.3e} "
                      f"{bs:>18.4e} {ts:>9.3f} {vmax:>10.4e}", flush=True)


def rates_table() -> None:
    print("raw levels (constant impedance until 9.85 s), held torque, minimum before 9.8 s")
    for rate, S in ((500, 64), (1000, 32), (2000, 8)):
        pb = problem_at(rate)
        res = simulate_problem(pb, method="raw", trigger="time", storage="v2", substeps=S).runs["raw"]
        ser = storage_series(res, "v2", pb.alpha())
        b, tb = _minimum(res, ser, "balance", before=9.8)
        rel = b / ser["V"].max()
        print(f"{rate:>5} Hz, S = {S:>2}: B_min {b:+.3e} J at {tb:.4f} s ({rel:+.2e} of V_max)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=float, nargs="+", default=[500, 1000], help="control rates [Hz]")
    ap.add_argument("--holds", nargs="+", default=["torque", "impedance"], choices=("torque", "impedance"))
    ap.add_argument("--substeps", type=int, nargs="+", default=[2, 4, 8, 16, 32, 64])
    ap.add_argument("--raw-rates", action="store_true", help="also the raw levels' control-rate table")
    args = ap.parse_args()
    t0, c0 = time.perf_counter(), time.process_time()
    print(f"load average {os.getloadavg()[0]:.2f}", flush=True)
    substeps_table(args.rates, args.holds, sorted(args.substeps))
    if args.raw_rates:
        rates_table()
    print(f"wall {time.perf_counter() - t0:.1f} s, CPU {time.process_time() - c0:.1f} s (compiles run in gcc "
          f"subprocesses, not counted), load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
