"""Rigorous enclosures of kitune's CasADi graphs: an SX Function evaluated in ball arithmetic.

CasADi has no interval arithmetic (casadi issue #1879), so this module walks the instructions
of an SX ``Function`` and applies each operation to python-flint's ``arb`` balls, whose every
operation rounds outwards. ``IntervalFunction`` does the walk; ``BoxEnclosure`` adds the
mean-value form with the AD Jacobian (also an SX Function, walked the same way) and intersects
it with the direct one: the direct enclosure's width shrinks linearly with the box, the
mean-value form's quadratically.

python-flint is an optional dependency (``pip install 'kitune[certify]'``); it is imported on
first use, with a clear message when it is missing.
"""

import math
import operator
from typing import NamedTuple

import casadi as ca

from .errors import ActuatorError, UnknownQuantityError

__all__ = ["IntervalFunction", "BoxEnclosure", "Enclosed", "MissingDependencyError",
           "flint_arb", "lower", "upper", "interval", "meet", "supported_ops"]


class MissingDependencyError(ActuatorError, ImportError):
    """An optional dependency a command needs is not installed."""


def flint_arb():
    """python-flint's ``arb`` type, or a clear error naming the extra that installs it.

    Returns
    -------
    type
    """
    try:
        from flint import arb
    except ImportError as err:
        raise MissingDependencyError(
            "certificates need python-flint's rigorous ball arithmetic, which is not "
            "installed: pip install 'kitune[certify]' (or pip install python-flint)") from err
    return arb


def interval(lo, hi):
    """The ball enclosing the real interval [lo, hi].

    Parameters
    ----------
    lo, hi : float
        Ends, lo <= hi [any unit].

    Returns
    -------
    flint.arb
    """
    arb = flint_arb()
    return arb(lo) if lo == hi else arb(lo).union(arb(hi))


def lower(x):
    """A float not above any point of the ball ``x`` (-inf when it is not finite).

    Parameters
    ----------
    x : flint.arb
        A ball.

    Returns
    -------
    float
    """
    if not x.is_finite():
        return -math.inf
    lo = x.lower()
    v = float(lo)
    return math.nextafter(v, -math.inf) if lo < type(x)(v) else v


def upper(x):
    """A float not below any point of the ball ``x`` (+inf when it is not finite).

    Parameters
    ----------
    x : flint.arb
        A ball.

    Returns
    -------
    float
    """
    if not x.is_finite():
        return math.inf
    hi = x.upper()
    v = float(hi)
    return math.nextafter(v, math.inf) if hi > type(x)(v) else v


def _rules(arb):
    """op code -> function of balls. Comparisons and logic give {0}, {1} or [0, 1]."""
    zero, one = arb(0), arb(1)
    either = zero.union(one)

    def truth(certain_true, certain_false):
        return one if certain_true else zero if certain_false else either

    def sq(x):   # from the ends: a ball's own product x·x reaches below min(x)²
        lo, hi = x.lower(), x.upper()
        if lo <= 0 <= hi:
            return zero.union(x.abs_upper() ** 2).nonnegative_part()
        return (lo * lo).union(hi * hi)

    def pow_(x, y):
        if y.is_exact() and y.is_integer():
            n = int(y.unique_fmpz())
            even = sq(x) ** (abs(n) // 2) if n % 2 == 0 else x ** abs(n)
            return even if n >= 0 else one / even
        return x ** y

    def if_else_zero(c, x):
        if c.is_zero():
            return zero
        if not c.contains(0):
            return x
        return zero.union(x) if x.is_finite() else x

    def is_true(c):                          # a truth value: nonzero
        return not c.contains(0)

    two = arb(2)
    r = {
        ca.OP_ADD: operator.add, ca.OP_SUB: operator.sub, ca.OP_MUL: operator.mul,
        ca.OP_DIV: operator.truediv, ca.OP_NEG: operator.neg,
        ca.OP_TWICE: lambda x: two * x, ca.OP_INV: lambda x: one / x,
        ca.OP_SQ: sq, ca.OP_POW: pow_, ca.OP_CONSTPOW: pow_,
        ca.OP_SQRT: lambda x: x.sqrt(), ca.OP_EXP: lambda x: x.exp(),
        ca.OP_LOG: lambda x: x.log(), ca.OP_SIN: lambda x: x.sin(),
        ca.OP_COS: lambda x: x.cos(), ca.OP_TAN: lambda x: x.tan(),
        ca.OP_ASIN: lambda x: x.asin(), ca.OP_ACOS: lambda x: x.acos(),
        ca.OP_ATAN: lambda x: x.atan(), ca.OP_SINH: lambda x: x.sinh(),
        ca.OP_COSH: lambda x: x.cosh(), ca.OP_TANH: lambda x: x.tanh(),
        ca.OP_ATAN2: lambda y, x: arb.atan2(y, x), ca.OP_FABS: lambda x: abs(x),
        ca.OP_SIGN: lambda x: x.sgn(), ca.OP_FMIN: lambda x, y: x.min(y),
        ca.OP_FMAX: lambda x, y: x.max(y), ca.OP_EXPM1: lambda x: x.expm1(),
        ca.OP_LOG1P: lambda x: x.log1p(), ca.OP_HYPOT: lambda x, y: (x * x + y * y).sqrt(),
        ca.OP_ASSIGN: lambda x: x,
        ca.OP_LT: lambda x, y: truth(x < y, x >= y), ca.OP_LE: lambda x, y: truth(x <= y, x > y),
        ca.OP_EQ: lambda x, y: truth(x.is_exact() and y.is_exact() and x == y, not x.overlaps(y)),
        ca.OP_NE: lambda x, y: truth(not x.overlaps(y), x.is_exact() and y.is_exact() and x == y),
        ca.OP_NOT: lambda c: truth(c.is_zero(), is_true(c)),
        ca.OP_AND: lambda a, b: truth(is_true(a) and is_true(b), a.is_zero() or b.is_zero()),
        ca.OP_OR: lambda a, b: truth(is_true(a) or is_true(b), a.is_zero() and b.is_zero()),
        ca.OP_IF_ELSE_ZERO: if_else_zero,
    }
    return r


_OP_NAMES = {getattr(ca, n): n[3:].lower() for n in dir(ca) if n.startswith("OP_")}
#: Operations written as Python's own operators on balls (python-flint's arithmetic).
_INFIX = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}


def supported_ops():
    """Names of the CasADi operations the interval evaluator has rules for.

    Returns
    -------
    list of str
    """
    return sorted(_OP_NAMES[k] for k in _rules(flint_arb()))


class IntervalFunction:
    """An SX ``casadi.Function`` evaluated with every value a rigorous ``arb`` ball.

    Parameters
    ----------
    function : casadi.Function
        An SX Function (``Function.is_a("SXFunction")``); its outputs are read densely
        (structural zeros are exact zeros).

    Raises
    ------
    UnknownQuantityError
        An operation without an interval rule (the message names it).

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> f = IntervalFunction(ca.Function("f", [x], [ca.sin(x) * x]))
    >>> y = f([[interval(0.0, 0.5)]])[0][0]
    >>> lower(y) <= 0.0 and upper(y) >= math.sin(0.5) * 0.5
    True
    """

    def __init__(self, function):
        if not function.is_a("SXFunction"):
            raise TypeError(f"{function.name()} is not an SX Function")
        arb = flint_arb()
        rules = _rules(arb)
        # the instructions as straight-line Python source (one local per work slot): the
        # same operations on the same balls in the same order as a walk, without a walk's
        # dispatch per instruction
        names = {"zero": arb(0)}
        lines = [f"    o{i} = [zero] * {function.sparsity_out(i).numel()}"
                 for i in range(function.n_out())]
        where = [function.sparsity_out(i).find() for i in range(function.n_out())]
        for k in range(function.n_instructions()):
            op = function.instruction_id(k)
            i, o = function.instruction_input(k), function.instruction_output(k)
            if op == ca.OP_INPUT:
                lines.append(f"    w{o[0]} = args[{i[0]}][{i[1]}]")
            elif op == ca.OP_OUTPUT:
                lines.append(f"    o{o[0]}[{where[o[0]][o[1]]}] = w{i[0]}")
            elif op == ca.OP_CONST:
                names[f"c{k}"] = arb(function.instruction_constant(k))
                lines.append(f"    w{o[0]} = c{k}")
            elif op in _INFIX:
                lines.append(f"    w{o[0]} = w{i[0]} {_INFIX[op]} w{i[1]}")
            elif op == ca.OP_NEG:
                lines.append(f"    w{o[0]} = -w{i[0]}")
            elif op in rules:
                names[f"r{op}"] = rules[op]
                lines.append(f"    w{o[0]} = r{op}({', '.join(f'w{j}' for j in i)})")
            else:
                raise UnknownQuantityError(
                    f"the interval evaluator has no rule for CasADi's operation "
                    f"{_OP_NAMES.get(op, op)!r} in {function.name()}; it handles "
                    f"{', '.join(sorted(_OP_NAMES[c] for c in rules))}")
        lines.append(f"    return [{', '.join(f'o{i}' for i in range(function.n_out()))}]")
        exec(compile("def enclose(args):\n" + "\n".join(lines), function.name(), "exec"),
             names)
        self._enclose = names["enclose"]

    def __call__(self, args):
        """Enclose the outputs.

        Parameters
        ----------
        args : sequence of sequence of flint.arb
            One sequence of balls per input, one ball per nonzero (column-major) [the
            inputs' units].

        Returns
        -------
        list of list of flint.arb
            Per output, its entries in column-major order (dense).
        """
        return self._enclose(args)


class BoxEnclosure:
    """Enclosures of a vector function of a box: direct and mean-value, intersected.

    Parameters
    ----------
    x : casadi.SX, shape (n, 1)
        The box's coordinates.
    y : casadi.SX, shape (m, 1)
        The quantities, SX expressions of ``x`` only.
    name : str
        For messages.

    Notes
    -----
    For a box X with midpoint m, y(X) ⊂ y(m) + J(X)·(X - m), where J is CasADi's AD Jacobian
    enclosed over X (Moore's mean-value form). Its overestimation is O(width²) where the
    direct walk's is O(width); the intersection of the two is returned.
    """

    def __init__(self, x, y, name="quantities"):
        self.n, self.m = x.numel(), y.numel()
        self._f = IntervalFunction(ca.Function(name, [x], [y]))
        self._j = IntervalFunction(ca.Function(name + "_jac", [x], [ca.densify(ca.jacobian(y, x))]))
        self.point = ca.Function(name + "_point", [x], [y])
        self.arb = flint_arb()

    def __call__(self, box):
        """Enclose the quantities over a box.

        Parameters
        ----------
        box : sequence of (float, float)
            (low, high) per coordinate [its unit].

        Returns
        -------
        Enclosed
            ``values``: one ball per quantity holding its range over the box; ``jacobian``:
            rows of balls holding ∂y_i/∂x_j over the box; ``centre``: balls holding the
            quantities at the box's midpoint ``mid``; ``offsets``: balls holding X_j - mid_j.
        """
        arb = self.arb
        X = [interval(lo, hi) for lo, hi in box]
        mid = [(lo + hi) / 2 for lo, hi in box]
        direct = self._f([X])[0]
        centre = self._f([[arb(c) for c in mid]])[0]
        jac = self._j([X])[0]               # column-major (m, n)
        dx = [Xj - arb(c) for Xj, c in zip(X, mid)]
        values, rows = [], []
        for i in range(self.m):
            row = [jac[i + self.m * j] for j in range(self.n)]
            mv = centre[i]
            for g, d in zip(row, dx):
                mv += g * d
            values.append(meet(direct[i], mv))
            rows.append(row)
        return Enclosed(values, rows, centre, dx, mid)


class Enclosed(NamedTuple):
    """What ``BoxEnclosure`` returns for one box (see its ``__call__``)."""

    values: list
    jacobian: list
    centre: list
    offsets: list
    mid: list


def meet(a, b):
    """The intersection of two enclosures of one quantity (either, when one is not finite).

    Parameters
    ----------
    a, b : flint.arb
        Enclosures of the same number.

    Returns
    -------
    flint.arb
    """
    if not a.is_finite():
        return b
    if not b.is_finite():
        return a
    try:
        return a.intersection(b)
    except ValueError:   # disjoint enclosures cannot both be sound; keep the union, safely
        return a.union(b)
