"""Speed of the sampled-data (zero-order-hold) check (issue 13 target: a 30,001-sample profile
checked in <= 20 ms per axis, vectorised).

Run: .venv/bin/python benchmarks/sampled.py   (prints, per profile, the best and the median
wall time of 20 runs, the best and median CPU time of this process (time.process_time) and the
1-minute load average before and after; on a loaded machine the wall time includes waiting for
a core, the CPU time does not)
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

from vicopt.filters import filter_problem
from vicopt.problem import load_problem
from vicopt.sampled import check_sampled

ROOT = Path(__file__).resolve().parents[1]


def main(repeats: int = 20) -> None:
    problem = load_problem(ROOT / "problems" / "paper_1d.yaml")
    for method in ("v4-smooth", "v2"):
        profile = filter_problem(problem, method)
        storage = "v4" if method.startswith("v4") else "v2"
        check_sampled(profile, storage)  # warm-up
        load0 = os.getloadavg()[0]
        times, cpu = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            cert = check_sampled(profile, storage)
            times.append((time.perf_counter() - t0) * 1e3 / len(profile.axes))
            cpu.append((time.process_time() - c0) * 1e3 / len(profile.axes))
        load1 = os.getloadavg()[0]
        print(f"{method:<10} --storage {storage} --sampled: {profile.n_samples} samples per axis; "
              f"wall best {min(times):5.1f} ms, median {statistics.median(times):5.1f} ms; "
              f"CPU best {min(cpu):5.1f} ms, median {statistics.median(cpu):5.1f} ms (target <= 20); "
              f"load average {load0:.2f} -> {load1:.2f}; verdict {'holds' if cert.holds else 'fails'}, "
              f"worst period {cert.min_margin:.3g}")


if __name__ == "__main__":
    main()
