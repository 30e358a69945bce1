"""Replay V3's warm-attempt stall rule (window_solve.V3_WARM_STALL_ITER, V3_WARM_STALL_CORRECTED)
on the random suite's V3 designs: which warm first attempts it stops, and which it would stop
without its inertia corrections' condition (the KKT error alone).

    PYTHONPATH=. python benchmarks/v3_warm_rule.py [--seed 9] [--count 200] [--iters 8,12,20]

Every V3 design of the suite's first ``count`` problems runs with the rule off; each b-free warm
first attempt (mu0 window_solve.V3_WARM_MU0, bound push 1e-2) records what ipm.solve's ``stop``
receives at each iteration (its scaled KKT error, objective where feasible, barrier parameter and
the previous iteration's inertia correction delta). The rule (window_solve._WarmWatch) is then
replayed on those records for each iteration count listed, with the corrections' fraction
V3_WARM_STALL_CORRECTED and with 0 (the KKT error alone): an attempt it stops before its own end
counts as "converging" (a false alarm) or "failing" (its aim).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from random_problems import run_one, suite

import vicopt.designer.ipm as ipm
import vicopt.designer.window_solve as window_solve


def stops(rows, iters: int, fraction: float) -> int | None:
    """The iteration where window_solve._WarmWatch with these constants stops an attempt for its
    stall (rows: its recorded calls (it, kkt, f, mu, delta)), None where it does not."""
    saved = window_solve.V3_WARM_STALL_ITER, window_solve.V3_WARM_STALL_CORRECTED
    window_solve.V3_WARM_STALL_ITER, window_solve.V3_WARM_STALL_CORRECTED = iters, fraction
    try:
        watch = window_solve._WarmWatch()
        for row in rows:
            if watch(*row) and watch.reason == "stalled":
                return row[0]
        return None
    finally:
        window_solve.V3_WARM_STALL_ITER, window_solve.V3_WARM_STALL_CORRECTED = saved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--iters", default="8,12,20", help="comma-separated iteration counts to replay")
    args = ap.parse_args()
    window_solve.V3_WARM_STALL_ITER = 10 ** 9  # the rule off: the attempts as they run without it
    solve, attempts, name = ipm.solve, [], [None]

    def traced(nlp, x0, **kw):
        if kw.get("mu0") != window_solve.V3_WARM_MU0 or kw.get("bound_push", 1e-2) <= window_solve.V3_WARM_RETRY_PUSH:
            return solve(nlp, x0, **kw)
        rows, user = [], kw.get("stop")
        if user is None:  # not the V3 first warm attempt (only it has the watch)
            return solve(nlp, x0, **kw)

        def stop(it, kkt, f, mu, delta):
            rows.append((it, kkt, f, mu, delta))
            return user(it, kkt, f, mu, delta)

        res = solve(nlp, x0, **{**kw, "stop": stop})
        attempts.append((name[0], nlp.n, res.iterations, res.success, res.termination.name, rows))
        return res

    ipm.solve = traced
    for _, data in suite(tempfile.mkdtemp(), seed=args.seed, count=args.count):
        name[0] = data["name"]
        run_one(data, "v3")
    fails = [a for a in attempts if not a[3]]
    print(f"seed {args.seed}: {len(attempts)} warm first attempts, {len(fails)} not successful: "
          + ", ".join(f"{a[0]} ({a[1]} samples, {a[2]} it, {a[4]})" for a in fails))
    for iters in (int(v) for v in args.iters.split(",")):
        for fraction in (window_solve.V3_WARM_STALL_CORRECTED, 0.0):
            hit = [(a, stops(a[5], iters, fraction)) for a in attempts]
            hit = [(a, it) for a, it in hit if it is not None and it < a[2]]
            good = [f"{a[0]} ({a[1]}: {it} of {a[2]})" for a, it in hit if a[3]]
            bad = [f"{a[0]} ({a[1]}: {it} of {a[2]})" for a, it in hit if not a[3]]
            print(f"  {iters} iterations, corrected fraction {fraction:g}: stops {len(bad)} failing "
                  f"[{', '.join(bad)}] and {len(good)} converging [{', '.join(good[:6])}"
                  f"{', ...' if len(good) > 6 else ''}]", flush=True)


if __name__ == "__main__":
    main()
