"""Storage balance of the iiwa needle run against the number of integration sub-steps and the
control rate (docs/simulation.md, "What the balance measures on the needle").

Run: .venv/bin/python benchmarks/needle_balance.py [--rates]   (about 2 minutes; with --rates
another 2 minutes: the raw levels at 500, 1000 and 2000 Hz, minimum before the first stiffness
change)

Prints, per sub-step count S, the minimum of the balance with the supply integrated at the
sub-steps (simulate's ``storage_balance_min``) and with the samples' trapezoidal rule (what an
audit of a log computes), for the offline V2 design, time-scheduled.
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

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "needle_insertion.yaml"


def _minimum(res, ser, key, before=None):
    B = ser[key] if before is None else ser[key][res.t < before]
    i = int(np.argmin(B))
    return float(B[i]), float(res.t[i])


def substeps_table() -> None:
    pb = load_problem(PROBLEM)
    print("offline V2 design, --trigger time --storage v2")
    print(f"{'S':>3} {'B_min sub-steps [J]':>20} {'at t [s]':>9} {'/ V_max':>10} "
          f"{'B_min samples [J]':>18} {'at t [s]':>9}")
    for S in (1, 2, 4, 8, 16, 32, 64):
        res = simulate_problem(pb, method="offline", trigger="time", storage="v2", substeps=S).runs["offline"]
        ser = storage_series(res, "v2", pb.alpha())
        b, tb = _minimum(res, ser, "balance")
        bs, ts = _minimum(res, ser, "balance_samples")
        print(f"{S:>3} {b:>20.4e} {tb:>9.3f} {b / ser['V'].max():>10.3e} {bs:>18.4e} {ts:>9.3f}", flush=True)


def rates_table() -> None:
    print("raw levels (constant impedance until 9.85 s), minimum before 9.8 s")
    for rate, S in ((500, 64), (1000, 32), (2000, 8)):
        d = yaml.safe_load(PROBLEM.read_text())
        d["rate_hz"] = rate
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "needle.yaml"
            path.write_text(yaml.safe_dump(d))
            pb = load_problem(path)
        res = simulate_problem(pb, method="raw", trigger="time", storage="v2", substeps=S).runs["raw"]
        ser = storage_series(res, "v2", pb.alpha())
        b, tb = _minimum(res, ser, "balance", before=9.8)
        rel = b / ser["V"].max()
        print(f"{rate:>5} Hz, S = {S:>2}: B_min {b:+.3e} J at {tb:.4f} s ({rel:+.2e} of V_max)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", action="store_true", help="also the control-rate table")
    args = ap.parse_args()
    t0, c0 = time.perf_counter(), time.process_time()
    substeps_table()
    if args.rates:
        rates_table()
    print(f"wall {time.perf_counter() - t0:.1f} s, CPU {time.process_time() - c0:.1f} s, "
          f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
