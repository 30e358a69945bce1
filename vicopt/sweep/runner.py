"""Scheduling a sweep: resumable, parallel, with a progress bar; one table at the end.

Layout of the output directory::

    OUTDIR/sweep.json        the sweep as run (spec, counts, timings, a SweepStatus)
    OUTDIR/cases/<id>.json   one file per case run (written atomically): its id, index, values,
                             the sweep's identity, a CaseStatus ("ok" or "failed"), and its rows
    OUTDIR/results.csv       one row per case and method (or results.parquet)

A sweep that dies halfway (killed, interrupted, machine lost) is resumed by running the same
command again. A case is reused only when its file is valid JSON naming the same case id,
index, parameter values and sweep identity, with a row for every method and status ``ok``;
anything else (truncated, emptied, another case's file, a failed case) is run again. The sweep's
identity is a hash of what determines the results: the task, methods, mode, seed, samples,
parameters and the base problem's bytes (not how ``base`` is spelled, nor ``workers``), so a
changed sweep cannot silently reuse other cases' results. While cases have failed the command
exits 1; rerunning retries them.

Workers die with the sweep: each asks the kernel for SIGKILL when its parent exits (Linux
``PR_SET_PDEATHSIG``; elsewhere a thread watching the parent's pid), ignores SIGINT (the parent
handles it), and the parent kills its workers when it stops on an exception, SIGINT or SIGTERM.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import hashlib
import json
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Dict, List, Optional

from ..atomic import atomic_path, write_text_atomic
from ..errors import InputError
from ..problem import csv_files
from ..yamlsafe import loads_yaml
from .cases import Case, expand
from .spec import SweepSpec
from .tasks import run_case


class CaseStatus(str, Enum):
    """State of one case file (``status`` in ``cases/<id>.json``; the values are what is stored).

    Attributes
    ----------
    OK
        Every method of the case ran; the file is reused on a resume.
    FAILED
        A method raised (its row has an ``error``); the case is run again on a resume.
    """

    OK = "ok"
    FAILED = "failed"

    @classmethod
    def of(cls, value: object) -> "CaseStatus | None":
        """The status a case file stores, or None when it stores none that is known."""
        try:
            return cls(value)
        except ValueError:
            return None


class SweepStatus(str, Enum):
    """State of a sweep (``status`` in ``sweep.json``; the values are what is stored).

    Attributes
    ----------
    RUNNING
        Cases are being run (also what a sweep that died leaves behind).
    COMPLETE
        Every case succeeded.
    FAILED_CASES
        Finished, some cases failed; the command exits 1 and a rerun retries them.
    """

    RUNNING = "running"
    COMPLETE = "complete"
    FAILED_CASES = "failed_cases"


@dataclass(frozen=True)
class SweepResult:
    """What a sweep run did: case counts, the table path and its rows (``status``: a
    :class:`SweepStatus`)."""

    n_cases: int
    n_run: int
    n_reused: int
    wall_s: float
    table: Path
    rows: List[Dict[str, object]]
    n_failed: int = 0
    n_invalid: int = 0

    @property
    def status(self) -> SweepStatus:
        """:attr:`SweepStatus.COMPLETE` when no case failed, else :attr:`SweepStatus.FAILED_CASES`."""
        return SweepStatus.COMPLETE if self.n_failed == 0 else SweepStatus.FAILED_CASES


#: Fields of the sweep file that do not change results (excluded from its identity).
_NOT_IDENTITY = ("name", "base", "workers", "source_dir")


def _spec_hash(spec: SweepSpec, base_bytes: bytes) -> str:
    data = {k: v for k, v in spec.model_dump(mode="json").items() if k not in _NOT_IDENTITY}
    blob = json.dumps(data, sort_keys=True).encode() + b"\0" + hashlib.sha256(base_bytes).digest()
    return hashlib.sha256(blob).hexdigest()[:16]


# ------------------------------------------------------------------ workers
def _parent_watch(ppid: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != ppid:
            os._exit(1)


def _worker_init(ppid: int) -> None:
    """Run in each worker process: die with the parent, leave SIGINT to the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != ppid:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_parent_watch, args=(ppid,), daemon=True).start()


def _kill_workers(executor) -> None:
    procs = getattr(executor, "_processes", None) or {}
    for proc in list(procs.values()):
        try:
            proc.kill()
        except (OSError, AttributeError):
            pass
    for proc in list(procs.values()):
        try:
            proc.join(timeout=5)
        except (OSError, AttributeError, AssertionError):
            pass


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
        try:
            client = Client(scheduler, timeout=float(os.environ.get("VICOPT_SCHEDULER_TIMEOUT", "10")))
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError("--scheduler", scheduler, f"cannot be reached ({why})") from None
        return client.get_executor(), client
    return cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1, initializer=_worker_init,
                                  initargs=(os.getpid(),)), None


# ------------------------------------------------------------------ case files
def _case_record(case: Case, digest: str, rows: List[Dict[str, object]]) -> Dict[str, object]:
    failed = any(r.get("error") for r in rows)
    status = CaseStatus.FAILED if failed else CaseStatus.OK
    return {"case_id": case.case_id, "index": case.index, "values": case.values, "sweep": digest,
            "status": status.value, "rows": rows}


def _valid_record(path: Path, case: Case, digest: str, methods: List[str]) -> Optional[Dict[str, object]]:
    """The record of a finished case if its file is valid for this case and sweep, else None."""
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(rec, dict) or rec.get("case_id") != case.case_id or rec.get("index") != case.index:
        return None
    if rec.get("sweep") != digest or CaseStatus.of(rec.get("status")) is not CaseStatus.OK:
        return None
    if rec.get("values") != json.loads(json.dumps(case.values, default=float)):
        return None
    rows = rec.get("rows")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        return None
    if [r.get("method") for r in rows] != list(methods) or any(r.get("error") for r in rows):
        return None
    return rec


def _read_manifest(path: Path) -> Optional[dict]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return {}
    return data if isinstance(data, dict) else {}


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
        with atomic_path(path, "--table") as tmp:
            pq.write_table(pa.table(cols), str(tmp))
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
        File name of the result table in ``outdir``; ``.csv`` or ``.parquet``, no directory part.
    progress : bool
        Show a progress bar (rich).
    """
    t0 = time.perf_counter()
    out = Path(outdir)
    if Path(table).name != table or table in ("", ".", "..") or not table.endswith((".csv", ".parquet")):
        raise InputError("--table", table, "must be a file name ending in .csv or .parquet (it is written in OUTDIR)")
    if out.exists() and not out.is_dir():
        raise InputError("-o", str(out), "exists and is not a directory (a sweep writes a directory)")
    try:
        base_bytes = spec.base_path.read_bytes()
    except OSError as exc:
        raise InputError("base", str(spec.base_path), f"cannot be read ({exc.strerror or exc})") from None
    base = loads_yaml(base_bytes, str(spec.base_path), "base")
    if not isinstance(base, dict):
        raise InputError("base", str(spec.base_path), "is not a problem mapping")
    cases = expand(spec, base, base_dir=spec.base_path.parent)
    digest = _spec_hash(spec, base_bytes + _csv_text(cases).encode())
    manifest = out / "sweep.json"
    old = _read_manifest(manifest)
    if old and old.get("hash") != digest:
        raise InputError("outdir", str(out), "holds the results of a different sweep (or base problem); "
                         "use a new directory")
    if old == {}:
        print(f"vicopt sweep: {manifest} was damaged; rewritten (each case file is checked on its own)",
              file=sys.stderr)
    case_dir = out / "cases"
    methods = list(spec.methods)
    records: Dict[str, Dict[str, object]] = {}
    todo, n_invalid = [], 0
    for c in cases:
        path = case_dir / f"{c.case_id}.json"
        rec = _valid_record(path, c, digest, methods) if path.exists() else None
        if rec is not None:
            records[c.case_id] = rec
        else:
            todo.append(c)
            n_invalid += path.exists()  # damaged, another case's, another sweep's, or failed: redone
    n_run = 0
    executor, client = _executor(workers or spec.workers, scheduler) if todo else (None, None)
    try:  # nothing is written before the executor exists (an unreachable scheduler leaves no directory)
        case_dir.mkdir(parents=True, exist_ok=True)
        write_text_atomic(manifest, json.dumps({"hash": digest, "spec": spec.model_dump(mode="json"),
                                                "n_cases": len(cases), "status": SweepStatus.RUNNING.value},
                                               indent=2))
    except (OSError, InputError) as exc:
        if executor is not None:
            executor.shutdown(wait=False, cancel_futures=True)
        if client is not None:
            client.close()
        if isinstance(exc, InputError):
            raise
        raise InputError("-o", str(out), f"cannot be written ({exc.strerror or exc})") from None
    if todo:
        bar = None
        ok = False
        if progress:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

            bar = Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                           TimeRemainingColumn(), transient=False)
            bar.start()
            task_id = bar.add_task(f"{spec.name} ({spec.task})", total=len(cases), completed=len(cases) - len(todo))
        try:
            futures = {executor.submit(run_case, spec.task, methods, c.problem): c for c in todo}
            for fut in cf.as_completed(futures):
                case = futures[fut]
                try:
                    rows = fut.result()
                except Exception as exc:  # a dead worker fails its case, not the sweep
                    why = (str(exc).splitlines() or [""])[0] or type(exc).__name__
                    rows = [{"method": m, "error": f"{type(exc).__name__}: {why}"} for m in methods]
                rec = _case_record(case, digest, rows)
                write_text_atomic(case_dir / f"{case.case_id}.json", json.dumps(rec, default=float))
                records[case.case_id] = rec
                n_run += 1
                if bar is not None:
                    bar.advance(task_id)
            ok = True
        finally:
            if bar is not None:
                bar.stop()
            if client is not None:
                executor.shutdown(wait=False)
                client.close()
            else:
                if not ok:  # interrupted, terminated or failed: no worker outlives the sweep
                    _kill_workers(executor)
                executor.shutdown(wait=ok, cancel_futures=True)
    rows: List[Dict[str, object]] = []
    n_failed = 0
    for case in cases:
        rec = records[case.case_id]
        n_failed += CaseStatus.of(rec.get("status")) is CaseStatus.FAILED
        for r in rec["rows"]:
            rows.append({"case_id": case.case_id, "index": case.index, **case.values, "method": r["method"],
                         **{k: v for k, v in r.items() if k != "method"}})
    table_path = out / table
    _table(rows, table_path)
    wall = time.perf_counter() - t0
    result = SweepResult(len(cases), n_run, len(cases) - len(todo), wall, table_path, rows, n_failed, n_invalid)
    write_text_atomic(manifest, json.dumps({"hash": digest, "spec": spec.model_dump(mode="json"),
                                            "n_cases": len(cases), "n_run": n_run,
                                            "n_reused": len(cases) - len(todo), "n_failed": n_failed,
                                            "n_invalid_redone": n_invalid, "wall_s": wall,
                                            "status": result.status.value,
                                            "table": table}, indent=2))
    return result
