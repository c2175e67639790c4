"""Plain-text tables for the command line: aligned columns, units in the headers."""

import math

__all__ = ["format_table", "format_number", "REQUIREMENT_NAMES"]

#: A certified requirement's name in a table (its unit beside it, in brackets).
REQUIREMENT_NAMES = {"gain_margin": "gain margin", "decay_rate": "decay rate",
                     "damping": "damping", "phase_margin_deg": "phase margin"}


def format_number(value, digits=6):
    """A cell's text: numbers in at most ``digits`` significant digits.

    Parameters
    ----------
    value : object
        A number (any unit), str, bool or None.
    digits : int
        Significant digits for floats.

    Returns
    -------
    str
    """
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if value is None:
        return "-"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0:
        return "0"  # also -0.0
    return f"{value:.{digits}g}"


def format_table(headers, rows, *, align=None):
    """Rows of values under headers, columns padded to a common width.

    Parameters
    ----------
    headers : sequence of str
        Column titles, with units, e.g. ``"theta [deg]"``.
    rows : sequence of sequence
        Cell values (numbers are formatted with ``format_number``).
    align : sequence of str, optional
        ``"<"`` or ``">"`` per column; numbers right, text left by default.

    Returns
    -------
    str
    """
    cells = [[format_number(v) for v in row] for row in rows]
    if align is None:
        first = rows[0] if rows else headers
        align = [">" if isinstance(v, (int, float)) and not isinstance(v, bool) else "<"
                 for v in first]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]
    def line(values):
        return "  ".join(f"{v:{a}{w}}" for v, a, w in zip(values, align, widths)).rstrip()
    out = [line(headers), line(["-" * w for w in widths])]
    out += [line(r) for r in cells]
    return "\n".join(out)
