"""The documentation: a short README that links into docs/, and docs/ that builds
with `mkdocs build --strict` (which fails on a broken link or anchor)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_the_readme_is_short_and_starts_with_the_two_commands():
    lines = (REPO / "README.md").read_text().splitlines()
    assert len(lines) <= 200
    assert lines[3].endswith("bcaca-mav fly missions/paper_concave.yaml")
    assert lines[4].endswith("python -m pytest -n auto")
    assert (REPO / ".ci" / "run").read_text().rstrip().endswith(lines[4].split("&& ", 1)[1])


def test_the_readme_links_only_to_pages_that_exist():
    text = (REPO / "README.md").read_text()
    targets = re.findall(r"\]\((docs/[^)#]+)", text)
    assert targets
    for target in targets:
        assert (REPO / target).is_file(), target


def test_the_documentation_builds_strictly(tmp_path):
    pytest.importorskip("mkdocs", reason="mkdocs is in the test extra: pip install -e '.[test]'")
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    assert (tmp_path / "site" / "vehicles" / "index.html").is_file()
