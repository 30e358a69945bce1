"""How many V3 designs pass the held-profile certificate with their own b (docs/sampled.md,
"A V3 profile's own b": ``check_sampled(profile, "v3")``), and why the others fail.

Designs V3 (``vicopt.designer.design``, storage v3) on every STEP-th problem of the seeded random
suite (benchmarks/random_problems.suite, seed 9) and on paper_1d, and prints per axis: the
candidate V3 kept (the axis's note), the held verdict with the design's b (worst period margin
[-], periods failing, storage samples failing, the reason where b is no storage of (23)), and
two diagnostics of the derivation's conditions on b: the periods where the mean of b over the
period exceeds the held damping (the velocity direction, M_n[e', e'] = dt (d_n - b_bar_n) to
leading order), and the smallest (d - b)/d. Also the v3-held verdict of the same output (b from
d). CPU time (time.process_time) next to wall time, and the load average before and after.

    PYTHONPATH=. python benchmarks/v3_held.py [--step 5] [--count 200] [--jsonl out.jsonl] [--no-paper]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from random_problems import suite

from vicopt.designer import design, resolve
from vicopt.errors import InputError
from vicopt.problem import load_problem, problem_from_dict
from vicopt.profile import Profile
from vicopt.sampled import check_sampled

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def judge(name: str, problem) -> dict:
    rec = {"name": name}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        res = design(problem, resolve(problem, {"storage": "v3"}))
    except InputError as exc:
        rec.update(valid=False, error=str(exc)[:200])
        return rec
    rec.update(valid=True, success=bool(res.success), status=res.status.value,
               wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0, axes={})
    t = res.profile.t
    for n, ax in res.profile.axes.items():
        one = Profile(t=t, axes={n: ax})
        a = check_sampled(one, "v3").axes[0]
        h = check_sampled(one, "v3-held").axes[0]
        free = check_sampled(one, "v3", force="none").axes[0]
        d, b = np.asarray(ax.d, float), np.asarray(ax.extra["b"], float)
        bbar = 0.5 * (b[:-1] + b[1:])
        over = int(np.sum(bbar > d[:-1]))
        fails = ~(np.isfinite(a.margin) & (a.margin >= -a.tolerance))
        rec["axes"][n] = {
            "note": (res.axes[n].note or "")[:60], "status": res.axes[n].status.value,
            "holds": a.holds, "worst": a.min_margin, "t_worst": a.t_min, "violations": a.n_violations,
            "storage_violations": a.n_storage_violations, "reason": a.reason,
            "bbar_over_d": over, "fails_with_bbar_over_d": int(np.sum(fails & (bbar > d[:-1]))),
            "min_rel_d_minus_b": float(np.min((d - b) / np.where(d > 0, d, np.inf))),
            "free_violations": free.n_violations, "v3_held_holds": h.holds}
    return rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=int, default=5, help="every STEP-th suite problem (default 5: 40 of 200)")
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--jsonl", default=None)
    ap.add_argument("--no-paper", action="store_true")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    recs = []
    with tempfile.TemporaryDirectory() as tmp:
        probs = suite(tmp, 9, args.count)
        # every STEP-th problem, shifted by one more each time so that every class is sampled
        # (the suite cycles through its classes)
        pick = [j * args.step + j % args.step for j in range(args.count // args.step)]
        items = [(probs[i][1]["name"], problem_from_dict(probs[i][1])) for i in pick if i < len(probs)]
        if not args.no_paper:
            items.insert(0, ("paper_1d", load_problem(os.path.join(ROOT, "problems", "paper_1d.yaml"))))
        for name, problem in items:
            rec = judge(name, problem)
            recs.append(rec)
            if not rec["valid"]:
                print(f"{name:<28} refused: {rec['error'][:80]}")
                continue
            for n, a in rec["axes"].items():
                print(f"{name:<28} {n} {rec['cpu_s']:6.2f} s CPU {rec['wall_s']:6.2f} s wall  "
                      f"{'HOLDS' if a['holds'] else 'FAILS'} worst {a['worst']:10.3g} at {a['t_worst']:8.3f} s "
                      f"{a['violations']:6d} per. ({a['free_violations']:6d} free) {a['storage_violations']:4d} stor.  "
                      f"bbar>d {a['bbar_over_d']:6d} (of the failing {a['fails_with_bbar_over_d']:6d})  "
                      f"min (d-b)/d {a['min_rel_d_minus_b']:9.2g}  v3-held {'ok' if a['v3_held_holds'] else 'FAIL'}  "
                      f"[{a['status']}; {a['note']}]" + (f" reason: {a['reason'][:60]}" if a['reason'] else ""),
                      flush=True)
    valid = [r for r in recs if r["valid"] and r["name"] != "paper_1d"]
    axes = [a for r in valid for a in r["axes"].values()]
    print(f"suite problems designed {len(valid)} (refused {sum(not r['valid'] for r in recs)}); "
          f"held with own b: problems {sum(all(a['holds'] for a in r['axes'].values()) for r in valid)}/{len(valid)}, "
          f"axes {sum(a['holds'] for a in axes)}/{len(axes)}; v3-held of the same output: axes "
          f"{sum(a['v3_held_holds'] for a in axes)}/{len(axes)}")
    held_cands = [a for a in axes if "V2 optimum" in a["note"]]
    n_hold, n_v2 = sum(a["holds"] for a in axes), sum(a["holds"] for a in held_cands)
    print(f"axes kept as the V2 candidate (b = alpha m): {len(held_cands)}, of which hold "
          f"{n_v2}; other axes hold {n_hold - n_v2}/{len(axes) - len(held_cands)}; "
          f"failing axes with min (d-b)/d < 1e-6: "
          f"{sum((not a['holds']) and a['min_rel_d_minus_b'] < 1e-6 for a in axes)}, with a period where mean b > d: "
          f"{sum((not a['holds']) and a['bbar_over_d'] > 0 for a in axes)}")
    fails = sorted(a["worst"] for a in axes if not a["holds"])
    if fails:
        print(f"worst period of the failing axes: median {np.median(fails):.3g}, min {fails[0]:.3g}, "
              f"max {fails[-1]:.3g}")
    print(f"CPU {sum(r['cpu_s'] for r in valid):.1f} s, wall {sum(r['wall_s'] for r in valid):.1f} s; "
          f"load average after: {os.getloadavg()}")
    if args.jsonl:
        with open(args.jsonl, "w") as fh:
            for r in recs:
                fh.write(json.dumps(r, default=float) + "\n")


if __name__ == "__main__":
    main()
