"""Results that describe and serialise themselves: plain JSON-ready data for every result."""

import dataclasses
import enum
import math
from typing import ClassVar

import numpy as np

__all__ = ["Result", "jsonable", "format_gain", "gain_dict"]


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


def format_gain(k_i, p_max_bar=None, digits=4):
    """A gain with its unit, and in bar/(rad s) too where a pressure scale is known.

    Parameters
    ----------
    k_i : float
        The gain for the normalised control [1/(rad s)].
    p_max_bar : float or None
        Pressure at u = 1 [bar].
    digits : int
        Significant digits.

    Returns
    -------
    str

    Examples
    --------
    >>> format_gain(0.0003266, 4.0)
    'k_I = 0.0003266 1/(rad s) = 0.001306 bar/(rad s)'
    """
    text = f"k_I = {k_i:.{digits}g} 1/(rad s)"
    if p_max_bar is not None:
        text += f" = {k_i * p_max_bar:.{digits}g} bar/(rad s)"
    return text


def gain_dict(k_i, p_max_bar=None):
    """``{"k_i", "k_i_unit"}``, and ``"k_i_bar"`` where a pressure scale is known.

    Parameters
    ----------
    k_i : float or None
        The gain for the normalised control [1/(rad s)].
    p_max_bar : float or None
        Pressure at u = 1 [bar].

    Returns
    -------
    dict
    """
    out = {"k_i": k_i, "k_i_unit": "1/(rad s)"}
    if p_max_bar is not None and k_i is not None:
        out["k_i_bar"] = k_i * p_max_bar
    return out


class Result:
    """Base of the frozen result dataclasses: ``to_dict()`` gives their fields as plain data.

    A subclass lists the unit of each field in ``UNITS``; ``to_dict`` returns every field
    (inputs and outputs) through ``jsonable``, plus ``"units"``. Results whose command-line
    form differs (points per angle, degrees) override ``to_dict``.
    """

    UNITS: ClassVar[dict] = {}

    def to_dict(self):
        """The result as plain JSON-ready data, with its inputs and units.

        Returns
        -------
        dict
        """
        out = {f.name: jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}
        if self.UNITS:
            out["units"] = dict(self.UNITS)
        return out
