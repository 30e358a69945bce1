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
