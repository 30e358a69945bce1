"""Parameter sweeps: many variations of a problem, run in parallel, resumable.

:mod:`.spec` reads a sweep file, :mod:`.cases` expands it into cases, :mod:`.tasks` runs one
case (filter, solve, simulate or loop1d), :mod:`.runner` schedules cases on a ``concurrent.futures``
executor (local processes, or a Dask cluster) with a progress bar and gathers one table.
"""

from .runner import CaseStatus, SweepStatus, run_sweep
from .spec import SweepSpec, load_sweep

__all__ = ["CaseStatus", "SweepSpec", "SweepStatus", "load_sweep", "run_sweep"]
