"""Cost per interior-point iteration: paper_1d V4 designs and the full-grid solves of solve.py.

Prints the median CPU time (time.process_time) and wall time of ``--repeats`` V4 designs of
problems/paper_1d.yaml in one process, their iterations and ISE, the full-grid (no windows)
60 s / 6 s time ratio of ``benchmarks/solve.py`` (``--grid`` times) and the load average; with
``--trace`` also every interior-point iterate's objective and KKT error of one design (to
compare two versions' iterates), with ``--profile`` a cProfile of the designs; and the
interior point alone on each of the design's windows (CPU min and median of ``--repeats``), and
the CPU time of the first design (in a fresh process: the first unless ``--trace``) and of the
replays' set-up (``VectorFunction``) in it and in the later designs.

    PYTHONPATH=. python benchmarks/ipm_cost.py [--repeats 5] [--grid 3] [--trace F] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from solve import full_grid_solve

from vicopt.designer import design, ipm, resolve
from vicopt.designer.vectorize import VectorFunction
from vicopt.problem import load_problem, problem_from_dict

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--grid", type=int, default=3)
    ap.add_argument("--trace", default="", help="JSON file for the iterates of one design")
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    paper = load_problem(ROOT / "problems" / "paper_1d.yaml")
    opts = resolve(paper, {})
    setup = [0.0]  # CPU time in VectorFunction's set-up (reading the program from CasADi)
    vf_init = VectorFunction.__init__

    def timed_init(self, fun):
        c0 = time.process_time()
        vf_init(self, fun)
        setup[0] += time.process_time() - c0

    VectorFunction.__init__ = timed_init
    if args.trace:
        trace = []
        inner = ipm.solve

        def traced(nlp, x0, **kw):
            kw["progress"] = lambda it, mu, kkt: trace.append([it, mu, kkt])
            res = inner(nlp, x0, **kw)
            trace.append(["end", res.iterations, res.f, res.kkt_error, float(np.sum(res.x))])
            return res

        ipm.solve = traced
        design(paper, opts)
        ipm.solve = inner
        Path(args.trace).write_text(json.dumps(trace))
    windows = []  # the design's window NLPs and starts, for the solver alone
    inner = ipm.solve

    def grab(nlp, x0, **kw):
        windows.append((nlp, x0, kw))
        return inner(nlp, x0, **kw)

    ipm.solve = grab
    c0 = time.process_time()
    design(paper, opts)  # the first design of the process (unless --trace), also the warm-up
    first, first_setup = time.process_time() - c0, setup[0]
    setup[0] = 0.0
    ipm.solve = inner
    prof = cProfile.Profile() if args.profile else None
    rows = []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        if prof is not None:
            prof.enable()
        res = design(paper, opts)
        if prof is not None:
            prof.disable()
        rows.append((time.process_time() - c0, time.perf_counter() - t0))
    cpu = sorted(r[0] for r in rows)
    wall = sorted(r[1] for r in rows)
    print(f"paper_1d V4: CPU median {cpu[len(cpu) // 2]:.3f} s (min {cpu[0]:.3f}, max {cpu[-1]:.3f}), wall median "
          f"{wall[len(wall) // 2]:.3f} s, {res.iterations} iterations, ISE {res.ise:.6f} s, "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"  first design {first:.3f} s CPU, of it {first_setup * 1e3:.1f} ms VectorFunction set-up; later designs "
          f"{setup[0] / max(1, args.repeats) * 1e3:.1f} ms set-up each")
    if prof is not None:
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
    for nlp, x0, kw in windows:  # the interior point alone, on each window: min and median CPU
        cpu = []
        for _ in range(args.repeats):
            c0 = time.process_time()
            r = ipm.solve(nlp, x0, **kw)
            cpu.append(time.process_time() - c0)
        cpu.sort()
        print(f"  ipm.solve, window of {nlp.n} samples: CPU min {cpu[0] * 1e3:.1f} ms, median "
              f"{cpu[len(cpu) // 2] * 1e3:.1f} ms, {r.iterations} iterations, "
              f"{cpu[0] / r.iterations / (nlp.n + 2) * 1e9:.0f} ns per sample and iteration (min), f {r.f:.12g}")
    short = problem_from_dict({"name": "paper-6s", "rate_hz": 500, "duration_s": 6, "beta": 10,
                               "axes": {"x": {"mass": 10, "stiffness": [[0, 2], [0.5, 22], [4.0, 2]],
                                              "damping_ratio": 0.1}}})
    for _ in range(args.grid):
        c0 = time.process_time()
        t60, it60, n60 = full_grid_solve(paper)
        c60 = time.process_time() - c0
        c0 = time.process_time()
        t6, it6, n6 = full_grid_solve(short)
        c6 = time.process_time() - c0
        print(f"full grid: 60 s {t60:.3f} s wall {c60:.3f} s CPU ({it60} it), 6 s {t6:.3f} s wall {c6:.3f} s CPU "
              f"({it6} it): ratio wall {t60 / t6:.1f}, CPU {c60 / c6:.1f}; per sample and iteration "
              f"{t60 / n60 / it60 * 1e6:.2f} us vs {t6 / n6 / it6 * 1e6:.2f} us, load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
