"""Where V3's design time goes, against V4 on the same problem (issue 9 target: V3 <= 3 x V4).

V3 solves three candidates per axis (vicopt/designer/run.py): the V4 optimum (b = d), the V2
optimum (b = alpha m) and the b-free V3 solve started from the V4 optimum. This prints, per
random-suite problem, the CPU time (time.process_time) of a V4 design and of a V3 design split
into those three runs, with their interior-point iterations.

    PYTHONPATH=. python benchmarks/v3_breakdown.py [--problems 0,1,5,6,10,11,12]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from random_problems import suite

import vicopt.designer.run as run
from vicopt.designer import design, resolve
from vicopt.errors import InputError
from vicopt.problem import problem_from_dict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="0,1,5,6,10,11,12", help="comma-separated suite indices")
    args = ap.parse_args()
    idx = [int(a) for a in args.problems.split(",")]
    runs = []
    inner = run._run

    def timed(problem, storage, *a, **k):
        c0 = time.process_time()
        out = inner(problem, storage, *a, **k)
        runs.append((storage, time.process_time() - c0, out[2]))
        return out

    run._run = timed
    problems = suite(tempfile.mkdtemp(), count=max(idx) + 1)
    print(f"load {os.getloadavg()[0]:.1f}; CPU seconds")
    for i in idx:
        _, data = problems[i]
        p = problem_from_dict(data)
        cpu = {}
        parts = ""
        for storage in ("v4", "v3"):
            runs.clear()
            c0 = time.process_time()
            try:
                design(p, resolve(p, {"storage": storage}))
            except InputError as exc:  # e.g. V3 refuses a zero desired damping
                parts = f"{storage}: {exc}"
                break
            cpu[storage] = time.process_time() - c0
            if storage == "v3":
                names = ("V4 candidate", "V2 candidate", "V3 b-free")
                parts = ", ".join(f"{n} {t:.2f} s ({it} it)" for n, (_, t, it) in zip(names, runs, strict=False))
        ratio = f"{cpu['v3'] / cpu['v4']:.2f}" if len(cpu) == 2 else "n/a"
        print(f"{data['name']}: V4 {cpu.get('v4', float('nan')):.2f} s, V3 {cpu.get('v3', float('nan')):.2f} s, "
              f"ratio {ratio}; {parts}")


if __name__ == "__main__":
    main()
