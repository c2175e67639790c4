"""Shared fixtures: the model built once per session, the default parameters, Agg backend."""

import os
import shutil
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")
# compiled kernels of this test session go to a folder of its own, not the user's cache; the
# process that made it removes it at the end (pytest's, or xdist's controller: its workers
# inherit the variable)
_OWN_CACHE = None
if "KITUNE_CACHE_DIR" not in os.environ:
    _OWN_CACHE = os.environ["KITUNE_CACHE_DIR"] = tempfile.mkdtemp(prefix="kitune-kernels-")

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

from kitune.symbolic import build_actuator_model, preset  # noqa: E402

settings.register_profile("kitune", deadline=None, print_blob=True)
# CI replays the same examples every run (a failure there is then reproducible); local runs
# keep exploring new ones
settings.register_profile("ci", deadline=None, print_blob=True, derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "kitune")


def pytest_unconfigure(config):
    if _OWN_CACHE is not None:
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)


@pytest.fixture(scope="session")
def model():
    return build_actuator_model()


@pytest.fixture(scope="session")
def params():
    return preset("bonnaud2015-fig6")


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import sys
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")
