"""The seeded random-problem suite of benchmarks/random_problems.py, loaded once for the tests
that draw problems from it (benchmarks/ is not a package)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

if "random_problems" in sys.modules:
    rp = sys.modules["random_problems"]
else:
    _spec = importlib.util.spec_from_file_location(
        "random_problems", Path(__file__).resolve().parents[1] / "benchmarks" / "random_problems.py")
    rp = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(rp)
    sys.modules["random_problems"] = rp


def by_id(csv_dir, count, ids, seed=9):
    """The suite's problems (of the first ``count`` of seed ``seed``) whose id (``r9-074``, the
    name up to its second dash) is in ``ids``, as {id: problem dict}; their CSV files are
    written into csv_dir."""
    out = {}
    for _, d in rp.suite(csv_dir, seed=seed, count=count):
        pid = "-".join(d["name"].split("-")[:2])
        if pid in ids:
            out[pid] = d
    return out
