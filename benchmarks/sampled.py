"""Speed of the sampled-data (zero-order-hold) check (issue 13 target: a 30,001-sample profile
checked in <= 20 ms per axis, vectorised).

Run: .venv/bin/python benchmarks/sampled.py [--repeats R] [--full]
prints, per profile and storage of paper_1d (the smooth V4 filter with V4's own storage and with
the held V3 storage ``v3-held``, filter (19) with V2), the best and the median wall time of R
runs (default 20), the best and median CPU time of this process (time.process_time), the share
of periods computed (each run of identical consecutive periods is computed once) and the 1-minute
load average before and after. On a loaded machine the wall time includes waiting for a core,
the CPU time does not. ``--full`` also times the reference path that computes every period
(``reuse_repeats=False``), interleaved with the default one.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

from vicopt.filters import filter_problem
from vicopt.problem import load_problem
from vicopt.sampled import HELD_STORAGE, check_sampled, held_storage, storage_matrices
from vicopt.sampled.margins import _run_starts

ROOT = Path(__file__).resolve().parents[1]
CASES = (("v4-smooth", "v4"), ("v4-smooth", HELD_STORAGE), ("v2", "v2"))


def _computed_share(profile, storage, alpha) -> float:
    """Fraction of the periods of the first axis that are computed (first of a run of repeats)."""
    ax = next(iter(profile.axes.values()))
    k, d, m = np.asarray(ax.k, float), np.asarray(ax.d, float), float(ax.mass)
    if storage == HELD_STORAGE:
        P, _ = held_storage(k, d, m, profile.dt)
    else:
        P = storage_matrices(k, d, m, profile.dt, storage, alpha)
    starts = _run_starts(k[:-1], d[:-1], P[:-1], P[1:], None)
    return 1.0 if starts is None else starts.size / (k.size - 1)


def _time(profile, storage, reuse, repeats):
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        cert = check_sampled(profile, storage, reuse_repeats=reuse)
        wall.append((time.perf_counter() - t0) * 1e3 / len(profile.axes))
        cpu.append((time.process_time() - c0) * 1e3 / len(profile.axes))
    return wall, cpu, cert


def _line(label, wall, cpu):
    return (f"{label}: wall best {min(wall):5.1f} ms, median {statistics.median(wall):5.1f} ms; "
            f"CPU best {min(cpu):5.1f} ms, median {statistics.median(cpu):5.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--full", action="store_true", help="also time the path that computes every period")
    args = ap.parse_args()
    problem = load_problem(ROOT / "problems" / "paper_1d.yaml")
    profiles = {m: filter_problem(problem, m) for m in {c[0] for c in CASES}}
    for method, storage in CASES:
        profile = profiles[method]
        cert = check_sampled(profile, storage)  # warm-up
        share = _computed_share(profile, storage, cert.alpha)
        load0 = os.getloadavg()[0]
        if args.full:
            runs = {True: ([], []), False: ([], [])}
            for _ in range(args.repeats):        # interleaved: both paths see the same load
                for reuse in (True, False):
                    w, c, cert = _time(profile, storage, reuse, 1)
                    runs[reuse][0].extend(w)
                    runs[reuse][1].extend(c)
        else:
            w, c, cert = _time(profile, storage, True, args.repeats)
            runs = {True: (w, c)}
        load1 = os.getloadavg()[0]
        print(f"{method:<10} --storage {storage:<7} --sampled: {profile.n_samples} samples per axis, "
              f"{share:.1%} of the periods computed; load average {load0:.2f} -> {load1:.2f}; "
              f"verdict {'holds' if cert.holds else 'fails'}, worst period {cert.min_margin:.3g}")
        print("    " + _line("each run of repeats once", *runs[True]) + " (target <= 20)")
        if args.full:
            print("    " + _line("every period (reference) ", *runs[False]))


if __name__ == "__main__":
    main()
