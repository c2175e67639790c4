"""Shared fixtures: the model built once per session, the default parameters, Agg backend."""

import os
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")
# compiled kernels of this test session go to a folder of its own, not the user's cache
os.environ.setdefault("KITUNE_CACHE_DIR", tempfile.mkdtemp(prefix="kitune-kernels-"))

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

from kitune.symbolic import build_actuator_model, preset  # noqa: E402

settings.register_profile("kitune", deadline=None, print_blob=True)
# CI replays the same examples every run (a failure there is then reproducible); local runs
# keep exploring new ones
settings.register_profile("ci", deadline=None, print_blob=True, derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "kitune")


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
