"""Errors and warnings raised by kitune, and the one range-checking helper."""

import math

import numpy as np

__all__ = [
    "ActuatorError",
    "PhysicalRangeError",
    "ConfigError",
    "ModelFrozenError",
    "ConvergenceWarning",
    "InfeasibleError",
]


class ActuatorError(Exception):
    """Base class for toolkit errors."""


class PhysicalRangeError(ActuatorError, ValueError):
    """A physical input is outside its admissible range."""


class ConfigError(ActuatorError, ValueError):
    """A configuration document, preset name or override is malformed."""


class ModelFrozenError(ActuatorError, RuntimeError):
    """A built model was asked to change."""


class ConvergenceWarning(UserWarning):
    """An iterative step stopped early or fell back to another method."""


def _fmt(value):
    """Format a number for a message: short, but never hiding the offending digits."""
    if isinstance(value, (float, np.floating)) and math.isfinite(value):
        return f"{float(value):.6g}"
    return str(value)


def _interval(lo, hi, lo_open, hi_open):
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    lo_txt = "-inf" if lo is None else _fmt(lo)
    hi_txt = "inf" if hi is None else _fmt(hi)
    return f"{left}{lo_txt}, {hi_txt}{right}"


def _check_range(name, value, lo=None, hi=None, unit="", *, lo_open=False, hi_open=False,
                 what="the admissible range", hint=""):
    """Check that every element of ``value`` is finite and inside ``lo .. hi``.

    Parameters
    ----------
    name : str
        The argument's name as the caller spelled it, e.g. ``"geometry.b"``.
    value : float or array_like
        The value to check [unit].
    lo, hi : float or None
        Bounds [unit]; ``None`` means unbounded on that side.
    unit : str
        Unit shown after the value in the message.
    lo_open, hi_open : bool
        Whether the bound itself is excluded.
    what : str
        Name of the interval in the message.
    hint : str
        Sentence appended to the message.

    Returns
    -------
    value : float or ndarray
        The input, as a float (scalar input) or float array.

    Raises
    ------
    PhysicalRangeError
        Naming the first offending element, its value with units and the interval.
    """
    arr = np.asarray(value, dtype=float)
    flat = arr.ravel()
    bad = ~np.isfinite(flat)
    if lo is not None:
        bad |= (flat <= lo) if lo_open else (flat < lo)
    if hi is not None:
        bad |= (flat >= hi) if hi_open else (flat > hi)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        v = flat[k]
        label = name if arr.size == 1 else f"{name}[{k}]"
        unit_txt = f" {unit}" if unit else ""
        if not math.isfinite(v):
            msg = f"{label}={_fmt(v)} is not a finite number; it must lie in " \
                  f"{_interval(lo, hi, lo_open, hi_open)}{unit_txt}"
        elif lo == 0 and lo_open and hi is None:
            msg = f"{label}={_fmt(v)}{unit_txt} must be positive"
        else:
            msg = f"{label}={_fmt(v)}{unit_txt} is outside {what} " \
                  f"{_interval(lo, hi, lo_open, hi_open)}{unit_txt}"
        if hint:
            msg += f" ({hint})"
        raise PhysicalRangeError(msg)
    return float(arr) if arr.ndim == 0 else arr


class InfeasibleError(ActuatorError, ValueError):
    """No integral gain meets the requirements over the domain; the message says where and why."""
