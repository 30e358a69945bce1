"""The linter as a test, so that every merge runs it (``make lint`` runs it too, with mypy).

The rule set is ``[tool.ruff]`` in pyproject.toml. ruff is a test dependency: a missing ruff
fails here instead of skipping.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    res = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", "."],
                         cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_ruff_would_see_a_defect(tmp_path):
    # the same configuration reports an unused import and an undefined name
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\n\ndef f():\n    return undefined_name\n")
    res = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--config", str(ROOT / "pyproject.toml"),
                          "--output-format", "concise", str(bad)], capture_output=True, text=True)
    assert res.returncode == 1 and "F401" in res.stdout and "F821" in res.stdout


def test_no_file_points_outside_the_repository():
    # facts the project relies on live in docs/ (docs/conditions-and-filters.md, docs/robot-parameters.md)
    import re

    outside = re.compile(r"(/work/|(?<![\w.-])\.\./shared|(?<![\w/.-])shared/(robots|interfaces|paper)|"
                         r"theory\.md)")
    hits = []
    for top in ("vicopt", "tests", "docs", "notebooks", "problems", "sweeps", "robots", "benchmarks"):
        for path in sorted((ROOT / top).rglob("*")):
            text_file = path.suffix in (".py", ".md", ".ipynb", ".yaml", ".urdf", ".c", ".h", ".json")
            if not text_file or path == Path(__file__):
                continue
            for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                if outside.search(line):
                    hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    for name in ("README.md", "Makefile", "pyproject.toml"):
        for n, line in enumerate((ROOT / name).read_text().splitlines(), 1):
            if outside.search(line):
                hits.append(f"{name}:{n}: {line.strip()[:100]}")
    assert not hits, "\n".join(hits)


def test_mypy_passes_on_the_foundation():
    # [tool.mypy] files: the top-level modules (the foundation layer)
    res = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
