"""Scheduling a sweep: resumable, parallel, with a progress bar; one table at the end.

Layout of the output directory::

    OUTDIR/sweep.json        the sweep as run (spec, counts, timings)
    OUTDIR/cases/<id>.json   one file per finished case (written atomically)
    OUTDIR/results.csv       one row per case and method (or results.parquet)

A sweep that dies halfway (killed, interrupted, machine lost) is resumed by running the same
command again: cases whose file exists are not run again. Case ids are the case index and a hash
of its parameter values, so a changed sweep file cannot silently reuse other cases' results.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import yaml

from ..errors import InputError
from ..problem import csv_files
from ..profile_io import write_text_atomic
from .cases import expand
from .spec import SweepSpec
from .tasks import run_case


@dataclass(frozen=True)
class SweepResult:
    """What a sweep run did: case counts, the table path and its rows."""

    n_cases: int
    n_run: int
    n_reused: int
    wall_s: float
    table: Path
    rows: List[Dict[str, object]]


def _spec_hash(spec: SweepSpec, base_text: str) -> str:
    blob = json.dumps(spec.model_dump(mode="json"), sort_keys=True) + base_text
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _csv_text(cases) -> str:
    """Contents of the CSV files the cases' desired signals read (empty without any): part of the
    sweep's hash, so that a changed profile is not resumed with old results."""
    paths = sorted({str(p) for c in cases for p in csv_files(c.problem)})
    return "".join(f"\n{p}\n" + hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths)


def _executor(workers: Optional[int], scheduler: Optional[str]):
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise InputError("--scheduler", scheduler, "needs dask.distributed (pip install 'vicopt[dask]')") from None
        client = Client(scheduler)
        return client.get_executor(), client
    return cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1), None


def _table(rows: List[Dict[str, object]], path: Path) -> None:
    keys: List[str] = []
    for r in rows:
        keys.extend(k for k in r if k not in keys)
    if path.suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise InputError("--table", str(path), "Parquet output needs pyarrow (pip install pyarrow)") from None
        cols = {k: [r.get(k) for r in rows] for k in keys}
        tmp = path.with_suffix(".parquet.tmp")
        pq.write_table(pa.table(cols), tmp)
        os.replace(tmp, path)
        return
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    write_text_atomic(path, buf.getvalue())


def run_sweep(spec: SweepSpec, outdir: str | Path, workers: Optional[int] = None,
              scheduler: Optional[str] = None, table: str = "results.csv",
              progress: bool = True) -> SweepResult:
    """Run (or resume) a sweep into ``outdir``.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    outdir : path
        Output directory (created); an existing one must hold the same sweep.
    workers : int, optional
        Local worker processes (default: the spec's, else the number of cores).
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); its executor is used
        instead of local processes.
    table : str
        File name of the result table in ``outdir``; ``.csv`` or ``.parquet``.
    progress : bool
        Show a progress bar (rich).
    """
    t0 = time.perf_counter()
    out = Path(outdir)
    try:
        base_text = spec.base_path.read_text()
    except OSError as exc:
        raise InputError("base", str(spec.base_path), f"cannot be read ({exc.strerror or exc})") from None
    base = yaml.safe_load(base_text)
    if not isinstance(base, dict):
        raise InputError("base", str(spec.base_path), "is not a problem mapping")
    cases = expand(spec, base, base_dir=spec.base_path.parent)
    digest = _spec_hash(spec, base_text + _csv_text(cases))
    manifest = out / "sweep.json"
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if old.get("hash") != digest:
            raise InputError("outdir", str(out), "holds the results of a different sweep (or base problem); "
                             "use a new directory")
    case_dir = out / "cases"
    case_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(manifest, json.dumps({"hash": digest, "spec": spec.model_dump(mode="json"),
                                            "n_cases": len(cases), "status": "running"}, indent=2))
    done = {p.stem for p in case_dir.glob("*.json")}
    todo = [c for c in cases if c.case_id not in done]
    n_run = 0
    if todo:
        executor, client = _executor(workers or spec.workers, scheduler)
        bar = None
        if progress:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

            bar = Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                           TimeRemainingColumn(), transient=False)
            bar.start()
            task_id = bar.add_task(f"{spec.name} ({spec.task})", total=len(cases), completed=len(cases) - len(todo))
        try:
            futures = {executor.submit(run_case, spec.task, list(spec.methods), c.problem): c for c in todo}
            for fut in cf.as_completed(futures):
                case = futures[fut]
                rows = fut.result()
                write_text_atomic(case_dir / f"{case.case_id}.json", json.dumps(
                    {"case_id": case.case_id, "index": case.index, "values": case.values, "rows": rows},
                    default=float))
                n_run += 1
                if bar is not None:
                    bar.advance(task_id)
        finally:
            if bar is not None:
                bar.stop()
            if client is not None:
                executor.shutdown(wait=False)
                client.close()
            else:
                executor.shutdown(wait=False, cancel_futures=True)
    rows: List[Dict[str, object]] = []
    for case in cases:
        rec = json.loads((case_dir / f"{case.case_id}.json").read_text())
        for r in rec["rows"]:
            rows.append({"case_id": case.case_id, "index": case.index, **case.values, "method": r["method"],
                         **{k: v for k, v in r.items() if k != "method"}})
    table_path = out / table
    _table(rows, table_path)
    wall = time.perf_counter() - t0
    write_text_atomic(manifest, json.dumps({"hash": digest, "spec": spec.model_dump(mode="json"),
                                            "n_cases": len(cases), "n_run": n_run,
                                            "n_reused": len(cases) - len(todo), "wall_s": wall,
                                            "status": "complete", "table": table}, indent=2))
    return SweepResult(len(cases), n_run, len(cases) - len(todo), wall, table_path, rows)
