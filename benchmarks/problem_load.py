"""Load time of a continuous desired profile from CSV (issue 9 target: a 24,001-sample CSV
profile loads in <= 0.2 s).

The CSV is the sinusoidal profile of ``problems/sine_24s.yaml`` written with one row per 1 kHz
controller sample (24,001 rows, columns t, k, d) by ``problems/make_sine_profile.py``; the timed
work is ``load_problem`` (YAML, validation, reading and checking both CSV columns) plus
``desired_profile()`` (resampling onto the grid). With ``--list-form`` it also times the same
profile written the old way, one ``[t, k]`` breakpoint per sample in the YAML (slow: for
comparison only).

Run: .venv/bin/python benchmarks/problem_load.py [--repeats 7] [--list-form]
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from vicopt.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]


def _generator():
    spec = importlib.util.spec_from_file_location("make_sine_profile", ROOT / "problems" / "make_sine_profile.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _time_load(path: Path, repeats: int) -> list:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        prob = load_problem(path)
        prob.desired_profile()
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--list-form", action="store_true", help="also time one YAML breakpoint per sample")
    args = ap.parse_args()
    gen = _generator()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        gen.write(d / "sine_1khz.csv", 1000.0)
        rows = sum(1 for _ in open(d / "sine_1khz.csv")) - 1
        (d / "sine.yaml").write_text(
            "name: sine-1khz-csv\nrate_hz: 1000\nduration_s: 24\nbeta: 100\naxes:\n  x:\n    mass: 5\n"
            "    stiffness: {csv: sine_1khz.csv, column: k, interpolation: linear}\n"
            "    damping: {csv: sine_1khz.csv, column: d, interpolation: linear}\n")
        times = _time_load(d / "sine.yaml", args.repeats)
        prob = load_problem(d / "sine.yaml")
        n = prob.n_intervals + 1
        print(f"CSV form: {rows} rows, {n} grid samples; load + resample: first {times[0]:.4f} s, "
              f"median {statistics.median(times):.4f} s, max {max(times):.4f} s (target <= 0.2 s)")
        if args.list_form:
            data = gen.sine_profile(1000.0)
            lines = ", ".join(f"[{t:.12g}, {k:.12g}]" for t, k in data[:, :2])
            dl = ", ".join(f"[{t:.12g}, {v:.12g}]" for t, v in data[:, [0, 2]])
            (d / "list.yaml").write_text("name: sine-1khz-list\nrate_hz: 1000\nduration_s: 24\nbeta: 100\n"
                                         f"axes:\n  x:\n    mass: 5\n    stiffness: [{lines}]\n    damping: [{dl}]\n")
            size = (d / "list.yaml").stat().st_size
            lt = _time_load(d / "list.yaml", 1)
            lp = load_problem(d / "list.yaml")
            same = np.max(np.abs(lp.desired_axis("x").k - prob.desired_axis("x").k))
            print(f"list form (one breakpoint per sample, {size / 1e6:.1f} MB YAML): load {lt[0]:.2f} s; "
                  f"max |k difference| against the CSV form {same:.2g} N/m")


if __name__ == "__main__":
    main()
