"""``vicopt sweep SWEEP.yaml -o OUTDIR``: many variations of a problem, in parallel, resumable."""

from __future__ import annotations

from pathlib import Path

from ._vocabulary import add_output

NAME = "sweep"
HELP = "run a grid or random sweep over problem parameters (filter, solve, simulate or loop1d), resumable"
ORDER = 80


def _writes(args):
    return ["sweep.json", "cases/", args.table]


WRITES = {"output": _writes}


def add_arguments(p) -> None:
    p.add_argument("sweep", help="sweep file (YAML)")
    add_output(p, "directory", "output directory (rerun to resume)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: cores)")
    p.add_argument("--scheduler", default=None, help="Dask distributed scheduler address (tcp://host:port)")
    p.add_argument("--table", default="results.csv", help="result table file name (.csv or .parquet)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from ..errors import InputError, SolveError
    from ..sweep import SweepStatus, load_sweep, run_sweep

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", args.workers, "must be >= 1")
    if Path(args.table).name != args.table or not args.table.endswith((".csv", ".parquet")):
        raise InputError("--table", args.table, "must be a file name ending in .csv or .parquet (written in OUTDIR)")
    spec = load_sweep(args.sweep)
    res = run_sweep(spec, args.output, workers=args.workers, scheduler=args.scheduler, table=args.table,
                    progress=not args.no_progress)
    failed = sum(1 for r in res.rows if r.get("error"))
    redone = f", {res.n_invalid} invalid or failed case files redone" if res.n_invalid else ""
    print(f"sweep {spec.name}: {res.n_cases} cases ({res.n_run} run now, {res.n_reused} reused{redone}), "
          f"{len(res.rows)} rows, {failed} failed, {res.wall_s:.1f} s -> {res.table}")
    if res.status is SweepStatus.FAILED_CASES:
        first = next(r for r in res.rows if r.get("error"))
        raise SolveError(f"{res.n_failed} of {res.n_cases} cases failed (first: case {first['case_id']} "
                         f"{first['method']}: {first['error']}); rerun the same command to retry them")
    return 0
