"""Where V3's design time goes, against V4 on the same problem (issue 9 target: V3 <= 3 x V4).

V3 solves up to three candidates per axis (vicopt/designer/run.py): the V4 optimum without the
held conditions (b = d), the b-free V3 solve started from it, and the V2 optimum (b = alpha m)
on the axes where its objective bound does not exclude it. This prints, per random-suite
problem, the CPU time (time.process_time) of a V4 design and of a V3 design split into those
runs, with their interior-point iterations, and the load average.

    PYTHONPATH=. python benchmarks/v3_breakdown.py [--problems 0,1,5,6,10,11,12] [--seed 9]
        [--names r9-087-end,r31-154,...] [--problem problems/paper_1d.yaml ...] [--attempts]
        [--restart 0.1,2.8284e-3,1.5e-4,1.8e-6] [--front]

A name's seed is its own (r31-154-...: seed 31, index 154); --seed applies to --problems.
--problem (repeatable) designs a problem file instead of suite problems.
--restart MU0S solves every b-free window of the V3 design once more from that solve's own result
(the V3 optimum it found: no start can be closer) at each barrier parameter mu0 listed, with the
window's bound push and barrier rule, and prints the iterations beside the design's: what is left
to gain by a better start of the b-free solve (a start at V3's optimum still needs those).
--attempts also prints every interior-point run of the V3 design (ipm.solve: its window's
samples, mu0, bound push, iterations, termination, objective f = sum of stage costs in the
window's normalised units, the iterations spent at each barrier parameter, the iterations that
needed an inertia correction and the last correction delta, relative to the Newton matrix's
largest diagonal entry).
--front prints, for every iteration of a V3 interior-point run that starts at a feasible iterate
(c(x) > 0) and whose first trial point (the full step) leaves c(x) > 0, the stages where that trial
has c <= 0 (their range and count per constraint row, the rows in the stage functions' order; for
the held V3 b-free window (25), "held b", (27), "(27) held b", "held storage b"): where the
curved conditions stop the full step after each barrier decrease (docs/designer.md, "Where
paper_1d's b-free iterations go"). It evaluates c once more at every iterate (a diagnostic: its
CPU times are not the design's).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from random_problems import suite

import vicopt.designer.ipm as ipm
import vicopt.designer.run as run
import vicopt.designer.window_solve as window_solve
from vicopt.designer import design, resolve
from vicopt.errors import InputError
from vicopt.problem import load_problem, problem_from_dict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="0,1,5,6,10,11,12", help="comma-separated suite indices")
    ap.add_argument("--seed", type=int, default=9, help="the suite's seed of --problems")
    ap.add_argument("--names", default="", help="comma-separated suite problem names (instead of --problems)")
    ap.add_argument("--problem", action="append", default=[], help="a problem file (YAML; repeatable), instead of "
                    "suite problems")
    ap.add_argument("--attempts", action="store_true", help="print every interior-point run of the V3 design")
    ap.add_argument("--restart", default="", help="comma-separated mu0: re-solve each b-free window from its result")
    ap.add_argument("--front", action="store_true", help="print where the full step of a feasible V3 iterate leaves "
                    "c(x) > 0")
    args = ap.parse_args()
    if args.front:
        _trace_front()
    if args.attempts:
        _trace_attempts()
    restarts = [float(v) for v in args.restart.split(",")] if args.restart else []
    windows = _capture_b_free() if restarts else []
    if args.problem:
        want = [(None, path) for path in args.problem]
    elif args.names:  # the suite's names are r<seed>-NNN-class: NNN is the index
        want = [(int(a.split("-")[0][1:]), int(a.split("-")[1])) for a in args.names.split(",")]
    else:
        want = [(args.seed, int(a)) for a in args.problems.split(",")]
    runs = []
    inner = run._run

    def timed(problem, storage, *a, **k):
        c0 = time.process_time()
        out = inner(problem, storage, *a, **k)
        runs.append((storage, time.process_time() - c0, out[2]))
        return out

    run._run = timed
    csv_dir = tempfile.mkdtemp()
    suites = {seed: suite(csv_dir, seed=seed, count=max(i for s, i in want if s == seed) + 1)
              for seed in sorted({s for s, _ in want if s is not None})}
    print(f"load {os.getloadavg()[0]:.1f}; CPU seconds (time.process_time), wall in brackets")
    for seed, i in want:
        if seed is None:  # a problem file
            p = load_problem(i)
            data = {"name": p.name}
        else:
            _, data = suites[seed][i]
            p = problem_from_dict(data)
        cpu, wall = {}, {}
        parts = ""
        for storage in ("v4", "v3"):
            runs.clear()
            windows.clear()
            if args.attempts:
                _trace_attempts.state["on"] = storage == "v3"
            if args.front:
                _trace_front.state["on"] = storage == "v3"
            c0, w0 = time.process_time(), time.perf_counter()
            try:
                design(p, resolve(p, {"storage": storage}))
            except InputError as exc:  # e.g. V3 refuses a zero desired damping
                parts = f"{storage}: {exc}"
                break
            cpu[storage], wall[storage] = time.process_time() - c0, time.perf_counter() - w0
            if storage == "v3":
                names = {"v4": "V4 candidate", "v3": "V3 b-free", "v2": "V2 candidate"}
                parts = ", ".join(f"{names[s]} {t:.2f} s ({it} it)" for s, t, it in runs)
                if not any(s == "v2" for s, _, _ in runs):
                    parts += ", V2 candidate skipped (bound)"
        ratio = f"{cpu['v3'] / cpu['v4']:.2f}" if len(cpu) == 2 else "n/a"
        nan = float("nan")
        print(f"{data['name']} (load {os.getloadavg()[0]:.1f}): V4 {cpu.get('v4', nan):.2f} s "
              f"(wall {wall.get('v4', nan):.2f}), V3 {cpu.get('v3', nan):.2f} s (wall {wall.get('v3', nan):.2f}), "
              f"ratio {ratio}; {parts}")
        for nlp, _, kw, res in list(windows):
            line = [f"  b-free window {nlp.n} samples (mu0 {kw.get('mu0', 0.1):.3g}, push {kw['bound_push']:g}): "
                    f"design {res.iterations} it, {res.termination.name}, f {res.f:.9g}; from that result:"]
            for mu0 in restarts:
                c0 = time.process_time()
                r = ipm.solve(nlp, res.x, **{**kw, "mu0": mu0, "progress": None})
                where = "" if window_solve._feasible(r) else " (last iterate infeasible)"
                line.append(f"mu0 {mu0:.3g} {r.iterations} it {r.termination.name} f {r.f:.9g}{where} "
                            f"{time.process_time() - c0:.2f} s")
            print(line[0] + " " + "; ".join(line[1:]), flush=True)


def _capture_b_free() -> list:
    """Wrap window_solve._solve_nlp to record every V3 window solve that ends on a feasible
    iterate, as (nlp, x0, ipm.solve's keywords of its first run, result) (``--restart``)."""
    inner = window_solve._solve_nlp
    seen: list = []

    def recorded(nlp, x0, storage, free, opts, arrive, max_iter, progress, fallback=True, bound_push=1e-2,
                 mu0=None, barrier="monotone", *a, **k):
        out = inner(nlp, x0, storage, free, opts, arrive, max_iter, progress, fallback, bound_push, mu0, barrier,
                    *a, **k)
        res = out[0]
        if storage == "v3" and res.solver == "ipm" and window_solve._feasible(res):
            mu_min = window_solve.IPM_MU_MIN_V3_FREE
            kw = {"tol": window_solve.SOLVER_TOL, "max_iter": max_iter, "mu_min": mu_min, "bound_push": bound_push,
                  "barrier": barrier, **({} if mu0 is None else {"mu0": mu0})}
            seen.append((nlp, np.asarray(x0, float).copy(), kw, res))
        return out

    window_solve._solve_nlp = recorded
    return seen


def _trace_attempts() -> None:
    """Wrap ipm.solve (and its Cholesky factorisation) to print one line per interior-point run
    while a V3 design runs (``--attempts``)."""
    solve, cholesky = ipm.solve, ipm._cholesky
    state = {"on": False, "tries": 0, "first": None, "delta": 0.0}

    def counted(band):
        if not state["on"]:
            return cholesky(band)
        state["tries"] += 1
        if state["tries"] == 1:
            state["first"] = band[0].copy()
        else:  # a retry: the band plus delta I
            state["delta"] = float(np.max(band[0] - state["first"])) / max(1.0, float(np.max(state["first"])))
        return cholesky(band)

    def traced(nlp, x0, *a, **k):
        if not state["on"]:
            return solve(nlp, x0, *a, **k)
        per_mu: dict = {}
        corrected = [0]
        inner = k.get("progress")

        def progress(it, mu, kkt):
            per_mu[f"{mu:.2g}"] = per_mu.get(f"{mu:.2g}", 0) + 1
            corrected[0] += state["tries"] > 1
            state["tries"] = 0
            if inner is not None:
                inner(it, mu, kkt)

        state["tries"], state["delta"] = 0, 0.0
        c0 = time.process_time()
        res = solve(nlp, x0, *a, **{**k, "progress": progress})
        print(f"    ipm.solve {nlp.n} samples, mu0 {k.get('mu0', 0.1):.3g}, push {k.get('bound_push', 1e-2):g}: "
              f"{res.iterations} it, {res.termination.name}, f {res.f:.9g}, KKT {res.kkt_error:.2g}, "
              f"{time.process_time() - c0:.2f} s; it per mu {per_mu}; corrected {corrected[0]} "
              f"(last delta / max diag {state['delta']:.1e})", flush=True)
        return res

    ipm._cholesky = counted
    ipm.solve = traced
    _trace_attempts.state = state


def _trace_front() -> None:
    """Wrap ipm.solve to print, per V3 interior-point run, the stages where the first trial point
    of an iteration at a feasible iterate has c <= 0 (``--front``): the run's StageNLP with its
    ``derivatives`` (called once at every iterate) also evaluating c there, and its ``evaluate``
    (the trial points) recording the first call after it."""
    solve = ipm.solve
    state = {"on": False}

    def traced(nlp, x0, *a, **k):
        if not state["on"]:
            return solve(nlp, x0, *a, **k)
        at = {"feasible": False, "first": False, "it": 0, "mu": 0.0}
        lines = []
        inner = k.get("progress")

        def progress(it, mu, kkt):
            at["it"], at["mu"] = it, mu
            if inner is not None:
                inner(it, mu, kkt)

        def derivatives(Z, P, lam):
            c = np.asarray(nlp.evaluate(Z, P)[1])
            at["feasible"], at["first"] = bool(np.min(c, initial=np.inf) > 0), True
            return nlp.derivatives(Z, P, lam)

        def evaluate(Z, P):
            f, c = nlp.evaluate(Z, P)
            if at["first"] and at["feasible"]:
                bad = np.asarray(c) <= 0
                if bad.any():
                    cols = np.nonzero(bad.any(axis=0))[0] - 1  # stage i is centred on free sample i - 1
                    rows = {r: int(n) for r, n in enumerate(bad.sum(axis=1)) if n}
                    lines.append(f"      it {at['it']} mu {at['mu']:.2g}: full step c <= 0 on {len(cols)} stages "
                                 f"(samples {cols.min()}..{cols.max()}), per row {rows}")
            at["first"] = False
            return f, c

        res = solve(dataclasses.replace(nlp, derivatives=derivatives, evaluate=evaluate), x0, *a,
                    **{**k, "progress": progress})
        print(f"    front of the {nlp.n}-sample run (mu0 {k.get('mu0', 0.1):.3g}, {res.iterations} it): "
              f"{len(lines)} iterations at a feasible iterate whose full step left c > 0", flush=True)
        for line in lines:
            print(line, flush=True)
        return res

    ipm.solve = traced
    _trace_front.state = state


if __name__ == "__main__":
    main()
