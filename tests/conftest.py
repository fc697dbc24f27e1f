import os
from pathlib import Path

import pytest
from hypothesis import settings

# Property tests draw the same examples on every run, so that a failure in CI is
# the failure a developer gets back on their machine. BCACA_HYPOTHESIS_PROFILE=explore
# draws new examples each run (and keeps failing ones in .hypothesis/), to look for more.
settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("BCACA_HYPOTHESIS_PROFILE", "repeatable"))

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"


@pytest.fixture(autouse=True, scope="session")
def _plan_cache_in_tmp(tmp_path_factory):
    """The CLI keeps plans known on a vehicle under $XDG_CACHE_HOME; a test run keeps
    them in its own directory, never in the user's."""
    saved = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("xdg-cache"))
    yield
    if saved is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = saved


@pytest.fixture
def repo() -> Path:
    return REPO
