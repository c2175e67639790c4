"""The loop's linear analysis: margins and root loci at operating points, and the
python-control adapter (``lti``, the only module that calls python-control)."""

from ._margins import reported_phase_margin, delay_margin, OperatingLoop, operating_loop, \
    LoopMargins, loop_margins_all, MarginSweep, margin_sweep, point_columns, METHODS
from ._rlocus import RootLocusSweep, root_locus_sweep, breakaway_points

__all__ = ["lti", "reported_phase_margin", "delay_margin", "OperatingLoop", "operating_loop",
           "LoopMargins", "loop_margins_all", "MarginSweep", "margin_sweep", "point_columns",
           "METHODS", "RootLocusSweep", "root_locus_sweep", "breakaway_points"]


def __getattr__(name):
    """``lti`` loads on first use: python-control is a heavy import that commands such as
    ``kitune model`` never need."""
    if name == "lti":
        import importlib
        return importlib.import_module(".lti", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
