"""Expanding a sweep into cases: parameter values written into copies of the base problem."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from ..errors import InputError
from ..problem import absolute_csv_paths, problem_from_dict
from .spec import Range, SweepSpec


@dataclass(frozen=True)
class Case:
    """One variation: its id (stable across runs, for resuming), values and problem mapping."""

    case_id: str
    index: int
    values: Dict[str, object]
    problem: Dict[str, object]


def set_path(data: dict, path: str, value: object) -> None:
    """Set a value at a dotted path of a nested mapping/list, in place.

    Parameters
    ----------
    data : dict
        The base problem mapping (a copy per case).
    path : str
        Dotted keys and list indices, e.g. ``axes.x.stiffness.1.1``.
    value : object
        The value to set.

    Raises
    ------
    InputError
        A key that is not in the mapping, an index that is not in the list, or a path that goes
        below a plain value (named ``parameters.<path>``).
    """
    keys = path.split(".")
    node = data
    for i, key in enumerate(keys):
        last = i == len(keys) - 1
        if isinstance(node, list):
            try:
                idx = int(key)
                node[idx]
            except (ValueError, IndexError):
                raise InputError(f"parameters.{path}", key, "not an index of the list there") from None
            if last:
                node[idx] = value
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if key not in node:
                raise InputError(f"parameters.{path}", key, "no such key in the base problem")
            if last:
                node[key] = value
            else:
                node = node[key]
        else:
            raise InputError(f"parameters.{path}", key, "path goes below a value")


def _draw(rng: np.random.Generator, spec) -> object:
    if isinstance(spec, Range):
        if spec.log:
            return float(math.exp(rng.uniform(math.log(spec.low), math.log(spec.high))))
        return float(rng.uniform(spec.low, spec.high))
    return spec[int(rng.integers(len(spec)))]


def case_id(values: Dict[str, object]) -> str:
    """Stable 12-hex-digit identifier of a case's parameter values (sha256 of their sorted JSON)."""
    blob = json.dumps(values, sort_keys=True, default=float).encode()
    return hashlib.sha256(blob).hexdigest()[:12]


def expand(spec: SweepSpec, base: dict, base_dir: Optional[Path] = None) -> List[Case]:
    """All cases of a sweep; each problem is validated here, so a bad value fails before any run.

    Parameters
    ----------
    spec : SweepSpec
        The sweep: grid (every combination) or random (``samples`` draws with ``seed``).
    base : dict
        The base problem mapping.
    base_dir : Path, optional
        The base problem's directory: CSV files of desired signals (also those set by a
        parameter, ``axes.x.stiffness.csv``) are relative to it, and each case's mapping carries
        them as absolute paths, so that worker processes anywhere find them.

    Returns
    -------
    list of Case
        In case order; ``case_id`` is ``{index:05d}-{hash of the values}``.

    Raises
    ------
    InputError
        A parameter path that does not exist, or a case whose problem is invalid (naming the case
        and its values).
    """
    keys = list(spec.parameters)
    if spec.mode == "grid":
        combos = [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*(spec.parameters[k] for k in keys))]
    else:
        rng = np.random.default_rng(spec.seed)
        combos = [{k: _draw(rng, spec.parameters[k]) for k in keys} for _ in range(spec.samples)]
    cases = []
    for i, values in enumerate(combos):
        prob = copy.deepcopy(base)
        for k, v in values.items():
            set_path(prob, k, v)
        prob["name"] = f"{base.get('name', 'case')}-{i}"
        if base_dir is not None:
            prob = absolute_csv_paths(prob, base_dir)
        try:
            problem_from_dict(prob)
        except InputError as exc:
            raise InputError(f"case {i} ({', '.join(f'{k}={v}' for k, v in values.items())}): {exc.field}",
                             exc.value, exc.reason) from None
        cases.append(Case(case_id=f"{i:05d}-{case_id(values)}", index=i, values=values, problem=prob))
    return cases
