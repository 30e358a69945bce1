"""Real-time factor of ``vicopt simulate`` on the needle-insertion scenario (issue 4: >= 100).

Usage::

    .venv/bin/python benchmarks/simulate.py [--repeat 5] [--problem problems/needle_insertion.yaml]

Prints, for the default run (v4-smooth filter in the loop, depth-triggered) and the other
variants, the best-of-N wall time of the 500 Hz loop, the real-time factor (simulated time /
wall time) and the time per control period; plus the one-off setup (CasADi graph, C code
generation and gcc, cached afterwards) and, for scale, bare Pinocchio stepping from Python
(``pin.aba`` twice per period, no controller). The machine is shared: the load average is
printed with the figures, rerun when it is low.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from vicopt.filters import filter_problem
from vicopt.problem import load_problem
from vicopt.sim.run import Simulator
from vicopt.sim.scenario import build_scenario

ROOT = Path(__file__).resolve().parents[1]


def best(fn, repeat):
    out = None
    for _ in range(repeat):
        r = fn()
        if out is None or r.wall_time_s < out.wall_time_s:
            out = r
    return out


def bare_pinocchio(sc, seconds: float = 2.0, substeps: int = 2) -> float:
    """Wall time per simulated second of pin.aba stepping (gravity compensation only)."""
    import pinocchio as pin

    m, d = sc.robot.model, sc.robot.data
    q, v = sc.x0[:7].copy(), np.zeros(7)
    h = sc.dt / substeps
    n = int(round(seconds / sc.dt))
    t0 = time.perf_counter()
    for _ in range(n):
        tau = pin.computeGeneralizedGravity(m, d, q)
        for _ in range(substeps):
            a = pin.aba(m, d, q, v, tau)
            v = v + h * a
            q = q + h * v
    return seconds / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default=str(ROOT / "problems" / "needle_insertion.yaml"))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    pb = load_problem(args.problem)
    t0 = time.perf_counter()
    sc = build_scenario(pb)
    sim = Simulator(sc)
    sim.compiled(sc.sim.substeps)
    setup = time.perf_counter() - t0
    print(f"problem {pb.name}: {pb.duration_s:g} s at {pb.rate_hz:g} Hz, {sc.sim.substeps} sub-steps, "
          f"backend {sim.compiled(sc.sim.substeps).backend}; setup {setup:.2f} s (build + codegen/gcc or cache)")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores\n")
    rows = []
    if sc.depth_triggered_possible:
        for m in ("v4-smooth", "v4", "v2", "raw"):
            rows.append((f"{m}, depth-triggered (filter in the loop)",
                         best(lambda m=m: sim.run_depth_triggered(m), args.repeat)))
    for m in ("v4-smooth", "raw"):
        prof = pb.desired_profile() if m == "raw" else filter_problem(pb, m)
        rows.append((f"{m}, time-scheduled (compiled chunks)",
                     best(lambda m=m, prof=prof: sim.run_profile(prof, m), args.repeat)))
    n = len(sc.t)
    print(f"{'run':48s} {'wall [s]':>9s} {'RTF':>7s} {'us/period':>10s}")
    for label, r in rows:
        print(f"{label:48s} {r.wall_time_s:9.4f} {r.real_time_factor:7.0f} {1e6 * r.wall_time_s / n:10.2f}")
    rtf_bare = bare_pinocchio(sc)
    print(f"{'bare Pinocchio from Python (no controller)':48s} {'':9s} {rtf_bare:7.0f} {1e6 * sc.dt / rtf_bare:10.2f}")
    default = rows[0][1]
    print(f"\nreal-time factor of the default run: {default.real_time_factor:.0f} (target >= 100)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
