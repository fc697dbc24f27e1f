"""The suite's own output: its last line says how many tests passed.

The README's test command (`python -m pytest`, also what .ci/run runs) and the
usual `python -m pytest -q` must both end with "N passed in X s". A `-q` in
pyproject's addopts plus one on the command line makes `-qq`, which drops that
line, so a CI log would no longer say how many tests ran.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ONE_TEST = "tests/test_config.py::test_good_minimal_file_gets_defaults"


@pytest.mark.parametrize("extra", [[], ["-q"]], ids=["readme-command", "with-q"])
def test_last_line_counts_the_passed_tests(repo: Path, extra: list[str]) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "pytest", *extra, "-p", "no:cacheprovider", ONE_TEST],
        cwd=repo,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTEST_ADDOPTS": ""},
    )
    assert run.returncode == 0, run.stdout + run.stderr
    last = run.stdout.strip().splitlines()[-1]
    assert re.search(r"\b1 passed in \d", last), f"last line: {last!r}"
