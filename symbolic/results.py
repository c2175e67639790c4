"""Results that describe and serialise themselves: plain JSON-ready data for every result."""

import dataclasses
import enum
import math
from typing import ClassVar, NamedTuple

import numpy as np

__all__ = ["Result", "GainScale", "jsonable", "format_gain", "gain_dict", "with_gain_unit"]


def jsonable(value):
    """Plain JSON-ready data: arrays to lists, complex to [re, im], inf and nan to None.

    Parameters
    ----------
    value : object
        Numbers, arrays, strings, enums, results, and dicts, lists or tuples of them.

    Returns
    -------
    object
        Made of dict, list, str, int, float, bool and None only.

    Examples
    --------
    >>> import numpy as np
    >>> jsonable({"gm": np.inf, "poles": np.array([-1 + 2j]), "ok": np.bool_(True)})
    {'gm': None, 'poles': [[-1.0, 2.0]], 'ok': True}
    """
    if hasattr(value, "to_dict") and not isinstance(value, type):
        return value.to_dict()
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            if np.isfinite(value).all():
                return value.tolist()
            return np.where(np.isfinite(value), value.astype(object), None).tolist()
        if value.dtype.kind in "biu":
            return value.tolist()
        return [jsonable(v) for v in value]
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, complex):
        return [jsonable(value.real), jsonable(value.imag)]
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    raise TypeError(f"cannot make {type(value).__name__} JSON-ready")


class GainScale(NamedTuple):
    """How an integral gain reads: its own unit, and bar/(rad s) per unit of it.

    Attributes
    ----------
    unit : str
        ``"1/(rad s)"`` for the normalised control u, ``"bar/(rad s)"`` for a control in bar.
    bar : float or None
        bar/(rad s) per unit of the gain: P_max for u, 1 for a control in bar; None when no
        pressure scale is known.
    """

    unit: str = "1/(rad s)"
    bar: float | None = None

    def to_dict(self):
        """``{"unit", "bar"}``."""
        return {"unit": self.unit, "bar": self.bar}


def format_gain(k_i, scale=None, digits=4):
    """A gain with its unit, and in bar/(rad s) too where a pressure scale is known.

    Parameters
    ----------
    k_i : float
        The gain [``scale.unit``].
    scale : GainScale or None
        Its unit and pressure scale (``params.pressure.gain_scale``); None: normalised, no
        pressure scale.
    digits : int
        Significant digits.

    Returns
    -------
    str

    Examples
    --------
    >>> format_gain(0.0003266, GainScale("1/(rad s)", 4.0))
    'k_I = 0.0003266 1/(rad s) = 0.001306 bar/(rad s)'
    >>> format_gain(0.005, GainScale("bar/(rad s)", 1.0))
    'k_I = 0.005 bar/(rad s)'
    """
    scale = scale or GainScale()
    text = f"k_I = {k_i:.{digits}g} {scale.unit}"
    if scale.bar is not None and scale.unit != "bar/(rad s)":
        text += f" = {k_i * scale.bar:.{digits}g} bar/(rad s)"
    return text


def gain_dict(k_i, scale=None):
    """``{"k_i", "k_i_unit"}``, and ``"k_i_bar"`` where a pressure scale is known.

    Parameters
    ----------
    k_i : float or None
        The gain [``scale.unit``].
    scale : GainScale or None
        Its unit and pressure scale; None: normalised, no pressure scale.

    Returns
    -------
    dict
    """
    scale = scale or GainScale()
    out = {"k_i": k_i, "k_i_unit": scale.unit}
    if scale.bar is not None and k_i is not None:
        out["k_i_bar"] = k_i * scale.bar
    return out


def with_gain_unit(units, scale):
    """A ``_UNITS`` dict with the gain unit of ``scale``: "1/(rad s)" entries become
    "bar/(rad s)", and the control ``u`` "bar", when the control is a pressure.

    Parameters
    ----------
    units : dict
        Field name -> unit, written for the normalised control.
    scale : GainScale or None
        The gain's unit and pressure scale.

    Returns
    -------
    dict

    Examples
    --------
    >>> with_gain_unit({"k_i": "1/(rad s)", "u": "-"}, GainScale("bar/(rad s)", 1.0))
    {'k_i': 'bar/(rad s)', 'u': 'bar'}
    """
    if scale is None or scale.unit == "1/(rad s)":
        return dict(units)
    return {k: scale.unit if v == "1/(rad s)" else _PER_BAR.get(k, v) for k, v in units.items()}


#: Units of the fields that scale with the control, when it is a pressure in bar.
_PER_BAR = {"u": "bar", "u_eq": "bar", "u_eq_gravity": "bar", "f": "N m/bar",
            "df": "N m/(rad bar)"}


class Result:
    """Base of the frozen result dataclasses: ``to_dict()`` gives their fields as plain data.

    A subclass lists the unit of each field in ``_UNITS`` (written for the normalised
    control); ``units`` gives them for this result (in bar where its ``gain_scale`` says the
    control is a pressure), and ``to_dict`` returns every field (inputs and outputs) through
    ``jsonable``, plus those ``"units"``. Results whose command-line
    form differs (points per angle, degrees) override ``to_dict``.
    """

    _UNITS: ClassVar[dict] = {}

    @property
    def units(self) -> dict:
        """The unit of each field of this result: its gains in the result's own gain unit.

        Returns
        -------
        dict of str to str
        """
        return with_gain_unit(self._UNITS, getattr(self, "gain_scale", None))

    def to_dict(self):
        """The result as plain JSON-ready data, with its inputs and units.

        Returns
        -------
        dict
        """
        out = {f.name: jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}
        if self._UNITS:
            out["units"] = self.units
        return out
