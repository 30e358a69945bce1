"""Speed and quality of the offline designer (issue targets).

- one axis of problems/paper_1d.yaml (60 s at 500 Hz, 30,000 intervals): solve <= 0.2 s wall;
- cost linear in the horizon: full-grid solve (no windows) 60 s against 6 s, ratio <= 12;
- the 3-axis problem (problems/three_axis.yaml; needle_insertion.yaml if present) <= 1.5 s;
- ISE(offline V4) <= 0.3 ISE(filter (36)) on paper_1d; offline better than the online V4 filters
  on every shipped problem.

Wall times include everything ``vicopt.designer.design`` does (initial-guess filter run, window
solves, the final certificate check). The machine is shared: rerun when ``uptime`` is low.

- the 24 s sinusoidal profile (problems/sine_24s.yaml) at 1, 2 and 4 kHz: <= 2 s at 1 kHz,
  <= 8 s at 4 kHz;
- ``--suite N``: the seeded random suite of benchmarks/random_problems.py (N problems, every
  class of issue 9) in every mode (v4, v2, v3, v4 free damping): success counts (certificate
  holds, ISE at most the filter's), statuses, wall-time percentiles, V3 / V4 time ratios; the
  records go to ``--jsonl FILE``; ``--workers W`` runs W processes.

Every time is printed as wall and CPU time (time.process_time of the designing process) with the
load average: the machine is shared.

Run: .venv/bin/python benchmarks/solve.py [--suite 200 --workers 2 --jsonl out/suite.jsonl [--modes v4]]
     .venv/bin/python benchmarks/solve.py --memory   (peak RSS of paper_1d at 1, 2 and 5 kHz)
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from vicopt.designer import design, resolve
from vicopt.designer import ipm
from vicopt.designer.transcription import DampingRule, WindowModel, stage_nlp
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import load_problem, problem_from_dict
from vicopt.sampled import held_bounds

ROOT = Path(__file__).resolve().parents[1]


def timed_design(problem, repeats=3, require_success=True, **opts):
    """Median wall time [s] over ``repeats`` designs, the CPU time [s] of that run
    (time.process_time: what the shared machine's load does not inflate as much) and the result."""
    times, res = [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        res = design(problem, resolve(problem, opts))
        times.append((time.perf_counter() - t0, time.process_time() - c0))
        if require_success:
            assert res.success, res.status
        else:  # a certified but unconverged result is reported, not hidden
            assert res.certificate.holds, res.status
    wall, cpu = sorted(times)[len(times) // 2]
    return wall, cpu, res


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.2f}"


def machine_reference() -> float:
    """CPU time [s] of a fixed pure-Python loop (1e7 integer additions), printed with the figures.
    CPU time is not load-free on a shared 2-core machine (one machine ran this loop in 0.64 to
    1.22 s of CPU within an hour, at load averages of 0.7 to 5), so a time is comparable with
    another one only next to this reference."""
    c0 = time.process_time()
    s = 0
    for i in range(10_000_000):
        s += i
    return time.process_time() - c0


def full_grid_solve(problem) -> float:
    """One IPM solve over all interior samples of axis x (no windows), from the smooth filter."""
    ax = problem.desired_axis("x")
    spec = problem.axes["x"]
    k_lo, k_hi = float(ax.k.min()), float(ax.k.max())
    rule = DampingRule(free=False, c=2 * spec.damping_ratio * np.sqrt(spec.mass))
    # the held V3 storage's conditions, as the V4 design imposes them (window_solve.solve_window)
    held_cap, held_eps = held_bounds(k_hi, float(ax.d.max()), spec.mass, problem.dt)
    model = WindowModel(storage="v4", mass=spec.mass, dt=problem.dt, alpha=0.0, k_lo=k_lo, dk=k_hi - k_lo,
                        damping=rule, d_lo=0.0, dd=1.0, b_ref=1.0, k_max=k_hi,
                        d_max=float(rule.of(np.array([k_hi]))[0]),
                        rho=1e-6, w_d=0.0, held_cap=held_cap, held_eps=held_eps)
    N = len(ax.k) - 1
    lo, hi = 2, N - 2
    n = hi - lo + 1
    g = (ax.k - k_lo) / (k_hi - k_lo)
    # stage parameters (transcription.WindowModel.stage_functions): gammabar, w, ebar, wd, active,
    # end (no stage of this block is centred on the last sample N)
    P = np.vstack([g[lo - 1:hi + 2], np.ones(n + 2), np.zeros(n + 2), np.zeros(n + 2), np.ones(n + 2),
                   np.zeros(n + 2)])
    t0 = time.perf_counter()
    nlp = stage_nlp(model, g[lo - 2:lo], g[hi + 1:hi + 3], P, np.zeros(n), np.ones(n))
    x0 = (filter_problem(problem, "v4-smooth").axes["x"].k[lo:hi + 1] - k_lo) / (k_hi - k_lo)
    res = ipm.solve(nlp, x0)
    wall = time.perf_counter() - t0
    assert res.success, res.status
    return wall, res.iterations, n


def sine_timings() -> None:
    base = load_problem(ROOT / "problems" / "sine_24s.yaml")
    for rate in (1000.0, 2000.0, 4000.0):
        prob = problem_from_dict({**base.model_dump(mode="json", exclude_none=True), "rate_hz": rate},
                                 base_dir=ROOT / "problems")
        wall, cpu, res = timed_design(prob, repeats=1, require_success=False)
        print(f"sine_24s at {rate:.0f} Hz ({prob.n_intervals + 1} samples): V4 design {wall:.2f} s wall, "
              f"{cpu:.2f} s CPU "
              f"(target {'<= 2' if rate == 1000 else '<= 8' if rate == 4000 else 'linear'}), {res.iterations} "
              f"iterations, {_load()}, {res.summary[:80]}")


def memory(rates=(1000.0, 2000.0, 5000.0), storage="v4") -> None:
    """Peak resident memory of one V4 design of paper_1d resampled to each rate (problems of the
    paper's shape at kHz rates), each in a fresh process (ru_maxrss of that child)."""
    import subprocess
    import sys

    code = ("import resource, sys, time\n"
            "from vicopt.designer import design, resolve\n"
            "from vicopt.problem import load_problem, problem_from_dict\n"
            "base = load_problem(sys.argv[1])\n"
            "prob = problem_from_dict({**base.model_dump(mode='json', exclude_none=True),"
            " 'rate_hz': float(sys.argv[2])}, base_dir=sys.argv[3])\n"
            "r0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            "t0, c0 = time.perf_counter(), time.process_time()\n"
            "res = design(prob, resolve(prob, {'storage': sys.argv[4]}))\n"
            "print(time.perf_counter() - t0, time.process_time() - c0, r0 / 1024,"
            " resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, prob.n_intervals + 1,"
            " res.status.value, res.iterations)\n")
    for rate in rates:
        out = subprocess.run([sys.executable, "-c", code, str(ROOT / "problems" / "paper_1d.yaml"), str(rate),
                              str(ROOT / "problems"), storage], capture_output=True, text=True, check=True)
        wall, cpu, r0, r1, n, status, its = out.stdout.split()
        print(f"paper_1d at {rate:.0f} Hz ({int(n)} samples), {storage}: peak RSS {float(r1):.0f} MB "
              f"({float(r0):.0f} MB after the imports), {float(wall):.1f} s wall, {float(cpu):.1f} s CPU, "
              f"{status}, {its} iterations, {_load()}")


def run_suite(count: int, workers: int, jsonl, modes=None, seed: int = 9) -> None:
    import json
    import sys
    import tempfile
    from concurrent.futures import ProcessPoolExecutor

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from random_problems import MODES, suite, summarise

    tmp = tempfile.mkdtemp(prefix="vicopt-suite-")
    modes = MODES if not modes else modes
    jobs = [(data, mode) for _, data in suite(tmp, seed=seed, count=count) for mode in modes]
    records = []
    print(f"random suite starts, {_load()}, machine reference {machine_reference():.2f} s CPU "
          "(pure-Python loop of 1e7 additions)")
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for rec in pool.map(_run_job, jobs, chunksize=1):
            records.append(rec)
            if jsonl is not None:
                with open(jsonl, "a") as fh:
                    fh.write(json.dumps(rec, default=float) + "\n")
    print(f"random suite: {count} problems x {len(modes)} modes in {time.perf_counter() - t0:.0f} s, "
          f"{workers} worker(s), load average {os.getloadavg()[0]:.2f}")
    for line in summarise(records):
        print("  " + line)


def _run_job(job):
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from random_problems import run_one

    return run_one(*job)


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--suite", type=int, default=0, help="run the random suite with this many problems")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seed", type=int, default=9,
                    help="seed of the random suite (9 is the one reported; others are problems never tuned on)")
    ap.add_argument("--jsonl", default=None)
    ap.add_argument("--modes", default="", help="comma-separated subset of v4,v2,v3,v4-free (suite only)")
    ap.add_argument("--memory", action="store_true", help="peak RSS of paper_1d at 1, 2 and 5 kHz")
    args = ap.parse_args()
    if args.suite:
        run_suite(args.suite, args.workers, args.jsonl, [m for m in args.modes.split(",") if m], args.seed)
        return
    if args.memory:
        memory()
        return
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores shared; timings perturbed by other jobs); "
          f"machine reference {machine_reference():.2f} s CPU (pure-Python loop of 1e7 additions)")
    sine_timings()
    paper = load_problem(ROOT / "problems" / "paper_1d.yaml")
    desired = paper.desired_profile()
    wall, cpu, res = timed_design(paper)
    cpu_paper = cpu
    f36 = ise(filter_problem(paper, "v4"), desired)
    print(f"paper_1d, one axis, 30,000 intervals: design {wall:.3f} s wall, {cpu:.3f} s CPU (target <= 0.2), "
          f"{_load()}, "
          f"{res.iterations} iterations, windows "
          + ", ".join(f"{w.t_lo:.2f}-{w.t_hi:.2f} s" for w in res.axes['x'].windows))
    print(f"  ISE offline V4 {res.ise:.4f} s, filter (36) {f36:.4f} s, ratio {res.ise / f36:.3f} (target <= 0.3); "
          f"starts {res.axes['x'].lead_s[0]:.2f} s before the up switch")
    short = problem_from_dict({"name": "paper-6s", "rate_hz": 500, "duration_s": 6, "beta": 10,
                               "axes": {"x": {"mass": 10, "stiffness": [[0, 2], [0.5, 22], [4.0, 2]],
                                              "damping_ratio": 0.1}}})
    t60, it60, n60 = full_grid_solve(paper)
    t6, it6, n6 = full_grid_solve(short)
    print(f"full grid (no windows): 60 s {t60:.3f} s ({n60} samples, {it60} it), 6 s {t6:.3f} s ({n6} samples, "
          f"{it6} it): ratio {t60 / t6:.1f} (target <= 12); per sample and iteration "
          f"{t60 / n60 / it60 * 1e6:.2f} us vs {t6 / n6 / it6 * 1e6:.2f} us")
    for name in ("three_axis.yaml", "needle_insertion.yaml"):
        path = ROOT / "problems" / name
        if not path.exists():
            print(f"{name}: not present")
            continue
        prob = load_problem(path)
        des = prob.desired_profile()
        wall, cpu, res = timed_design(prob)
        row = [f"{name}: {len(prob.axes)} axes, design {wall:.3f} s wall, {cpu:.3f} s CPU (target <= 1.5), "
               f"ISE offline V4 {res.ise:.4f}"]
        for m in ("v2", "v4", "v4-smooth"):
            row.append(f"{m} {ise(filter_problem(prob, m), des):.4f}")
        print(", ".join(row))
    wall3, cpu3, res3 = timed_design(paper, repeats=1, require_success=False, storage="v3")
    wall2, cpu2, res2 = timed_design(paper, repeats=1, storage="v2")
    state3 = "converged" if res3.success else "NOT converged: " + res3.status
    print(f"paper_1d V3 {res3.ise:.4f} ({wall3:.2f} s wall, {cpu3:.2f} s CPU, {cpu3 / cpu_paper:.1f} x V4; "
          f"{res3.axes['x'].note}; {state3}), V2 {res2.ise:.4f} "
          f"({wall2:.2f} s wall, {cpu2:.2f} s CPU), V2 filter (19) {ise(filter_problem(paper, 'v2'), desired):.4f}")
    wallf, cpuf, resf = timed_design(paper, repeats=1, storage="v4", damping="free")
    print(f"paper_1d V4 free damping {resf.ise:.4f} ({wallf:.2f} s wall, {cpuf:.2f} s CPU; windows: "
          + "; ".join(w.status for w in resf.axes["x"].windows) + ")")


if __name__ == "__main__":
    main()
