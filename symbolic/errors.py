"""Errors and warnings raised by kitune, and the checks whose messages they carry."""

import difflib
import math

import numpy as np

__all__ = [
    "ActuatorError",
    "PhysicalRangeError",
    "ConfigError",
    "ModelFrozenError",
    "ConvergenceWarning",
    "InfeasibleError",
    "OptionError",
    "OutputError",
    "UnknownQuantityError",
    "check_range",
    "check_interval",
    "check_choice",
    "check_count",
    "did_you_mean",
    "format_value",
]


class ActuatorError(Exception):
    """Base class for toolkit errors.

    Parameters
    ----------
    *args
        The message, which names each offending Python argument (``free``, ``theta0_deg``) or
        parameter (its TOML name, ``dynamics.viscous``) and the allowed range.
    arguments : tuple of str, optional
        The Python argument names the message uses, so that a front end can say them as the
        user wrote them (the command line says ``--free`` for ``free``).
    """

    def __init__(self, *args, arguments=()):
        super().__init__(*args)
        self.arguments = tuple(arguments)


class PhysicalRangeError(ActuatorError, ValueError):
    """A physical input is outside its admissible range."""


class ConfigError(ActuatorError, ValueError):
    """A configuration document, preset name or override is malformed."""


class ModelFrozenError(ActuatorError, RuntimeError):
    """A built model was asked to change."""


class ConvergenceWarning(UserWarning):
    """An iterative step stopped early or fell back to another method."""


class OptionError(ActuatorError, ValueError):
    """An option is not one of its allowed choices, or not of the allowed form."""


class OutputError(ActuatorError, OSError):
    """A result file cannot be written (a full disk, a folder that went away)."""


class UnknownQuantityError(ActuatorError, KeyError):
    """A quantity or parameter name that the model does not know; the message lists the known."""

    def __str__(self):  # KeyError would print the message quoted
        return str(self.args[0]) if self.args else ""


def _named(name):
    """The Python argument a check's message names, for a front end to say its own way
    (``("theta0_deg",)``); none for a TOML key or an option already spelled as typed."""
    return (name,) if name.isidentifier() else ()


def format_value(value):
    """A number for a message: short, but never hiding the offending digits.

    Parameters
    ----------
    value : object
        A number (any unit) or anything printable.

    Returns
    -------
    str
    """
    if isinstance(value, (float, np.floating)) and math.isfinite(value):
        return f"{float(value):.6g}"
    return str(value)


def _interval(lo, hi, lo_open, hi_open):
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    lo_txt = "-inf" if lo is None else format_value(lo)
    hi_txt = "inf" if hi is None else format_value(hi)
    return f"{left}{lo_txt}, {hi_txt}{right}"


def did_you_mean(word, options, listed=True):
    """'; did you mean 'x'?' for the closest of ``options``, else the list of them.

    Parameters
    ----------
    word : str
        What the user wrote.
    options : iterable of str
        The allowed words.
    listed : bool
        Without a close one, list them; False: say nothing.

    Returns
    -------
    str
    """
    options = list(options)
    close = difflib.get_close_matches(str(word), options, n=1, cutoff=0.5)
    if close:
        return f"; did you mean '{close[0]}'?"
    return f"; allowed: {', '.join(options)}" if listed else ""


def check_choice(name, value, choices):
    """Check that ``value`` is one of ``choices``.

    Parameters
    ----------
    name : str
        The argument's name as the caller spelled it.
    value : object
        The value given.
    choices : sequence of str
        The allowed values.

    Returns
    -------
    object
        ``value``.

    Raises
    ------
    OptionError
        Naming the value and the closest choice.
    """
    if value not in choices:
        raise OptionError(f"{name}={value!r} is not one of {', '.join(map(repr, choices))}"
                          f"{did_you_mean(value, choices) if isinstance(value, str) else ''}",
                          arguments=_named(name))
    return value


def check_count(name, value, lo=1, hi=None):
    """Check a whole number of points, steps or starts.

    Parameters
    ----------
    name : str
        The argument's name as the caller spelled it.
    value : int
        The count.
    lo, hi : int or None
        Smallest and largest allowed count; ``None``: no upper limit.

    Returns
    -------
    int

    Raises
    ------
    OptionError
        Not a whole number, or outside ``lo .. hi``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise OptionError(f"{name}={value!r} must be a whole number", arguments=_named(name))
    if value < lo or (hi is not None and value > hi):
        limit = f"at least {lo}" if hi is None else f"between {lo} and {hi:.3g}"
        raise OptionError(f"{name}={value} must be {limit}", arguments=_named(name))
    return int(value)


def check_interval(name, lo, hi, unit=""):
    """Check that ``lo < hi``, both finite.

    Parameters
    ----------
    name : str
        The interval's name as the caller spelled it, e.g. ``"--theta-range-deg"``.
    lo, hi : float
        Its ends [unit].
    unit : str
        Unit shown in the message.

    Returns
    -------
    lo, hi : float

    Raises
    ------
    PhysicalRangeError
        An empty, inverted or infinite interval.
    """
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        unit_txt = f" {unit}" if unit else ""
        raise PhysicalRangeError(f"{name} [{format_value(lo)}, {format_value(hi)}]{unit_txt} is "
                                 f"empty or inverted (or not finite); give LO < HI",
                                 arguments=_named(name))
    return lo, hi


def check_range(name, value, lo=None, hi=None, unit="", *, lo_open=False, hi_open=False,
                 what="the admissible range", hint="", positive=False):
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
    positive : bool
        Say "must be positive" for a value <= 0 (the range's low end is a small positive
        floor rather than a meaningful limit).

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
            msg = f"{label}={format_value(v)} is not a finite number; it must lie in " \
                  f"{_interval(lo, hi, lo_open, hi_open)}{unit_txt}"
        elif v <= 0 and (positive or (lo == 0 and lo_open)):
            msg = f"{label}={format_value(v)}{unit_txt} must be positive"
            if hi is not None:
                msg += f" ({what} is {_interval(lo, hi, lo_open, hi_open)}{unit_txt})"
        else:
            msg = f"{label}={format_value(v)}{unit_txt} is outside {what} " \
                  f"{_interval(lo, hi, lo_open, hi_open)}{unit_txt}"
        if hint:
            msg += f" ({hint})"
        raise PhysicalRangeError(msg, arguments=_named(name))
    return float(arr) if arr.ndim == 0 else arr


class InfeasibleError(ActuatorError, ValueError):
    """No integral gain meets the requirements over the domain; the message says where and why."""


class DataError(ActuatorError, ValueError):
    """A logged response cannot be used: a missing column, a bad cell, times out of order."""


class FitError(ActuatorError, RuntimeError):
    """A fit did not converge, or the data do not determine the parameters asked for."""
