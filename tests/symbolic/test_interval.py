"""The interval evaluator: every op code encloses CasADi's own float values, widths shrink."""

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kitune.symbolic.interval import BoxEnclosure, IntervalFunction, MissingDependencyError, \
    flint_arb, interval, lower, supported_ops, upper
from tests.strategies import operating_points

x, y = ca.SX.sym("x"), ca.SX.sym("y")
c = ca.SX.sym("c")
#: op -> (expression of x, y (and c), the op code it must contain, x's range, y's range)
CASES = {
    "add": (x + y, ca.OP_ADD, (-3, 3), (-3, 3)),
    "sub": (x - y, ca.OP_SUB, (-3, 3), (-3, 3)),
    "mul": (x * y, ca.OP_MUL, (-3, 3), (-3, 3)),
    "div": (x / y, ca.OP_DIV, (-3, 3), (0.2, 3)),
    "neg": (-x, ca.OP_NEG, (-3, 3), (0, 1)),
    "twice": (2 * x, ca.OP_TWICE, (-3, 3), (0, 1)),
    "inv": (1 / x, ca.OP_INV, (0.1, 3), (0, 1)),
    "sq": (x ** 2, ca.OP_SQ, (-3, 3), (0, 1)),
    "pow": (x ** y, ca.OP_POW, (0.1, 3), (-2, 2)),
    "pow_even": (x ** y, ca.OP_POW, (-3, 3), (2, 2)),
    "pow_odd": (x ** y, ca.OP_POW, (-3, 3), (3, 3)),
    "pow_negative": (x ** y, ca.OP_POW, (0.2, 3), (-2, -2)),
    "constpow": (x ** 2.5, ca.OP_CONSTPOW, (0, 4), (0, 1)),
    "sqrt": (ca.sqrt(x), ca.OP_SQRT, (0, 4), (0, 1)),
    "exp": (ca.exp(x), ca.OP_EXP, (-3, 3), (0, 1)),
    "log": (ca.log(x), ca.OP_LOG, (0.05, 4), (0, 1)),
    "sin": (ca.sin(x), ca.OP_SIN, (-7, 7), (0, 1)),
    "cos": (ca.cos(x), ca.OP_COS, (-7, 7), (0, 1)),
    "tan": (ca.tan(x), ca.OP_TAN, (-1.4, 1.4), (0, 1)),
    "asin": (ca.asin(x), ca.OP_ASIN, (-1, 1), (0, 1)),
    "acos": (ca.acos(x), ca.OP_ACOS, (-1, 1), (0, 1)),
    "atan": (ca.atan(x), ca.OP_ATAN, (-5, 5), (0, 1)),
    "sinh": (ca.sinh(x), ca.OP_SINH, (-3, 3), (0, 1)),
    "cosh": (ca.cosh(x), ca.OP_COSH, (-3, 3), (0, 1)),
    "tanh": (ca.tanh(x), ca.OP_TANH, (-3, 3), (0, 1)),
    "atan2": (ca.atan2(x, y), ca.OP_ATAN2, (-3, 3), (0.1, 3)),
    "fabs": (ca.fabs(x), ca.OP_FABS, (-3, 3), (0, 1)),
    "sign": (ca.sign(x), ca.OP_SIGN, (-3, 3), (0, 1)),
    "fmin": (ca.fmin(x, y), ca.OP_FMIN, (-3, 3), (-3, 3)),
    "fmax": (ca.fmax(x, y), ca.OP_FMAX, (-3, 3), (-3, 3)),
    "expm1": (ca.expm1(x), ca.OP_EXPM1, (-3, 3), (0, 1)),
    "log1p": (ca.log1p(x), ca.OP_LOG1P, (-0.9, 3), (0, 1)),
    "hypot": (ca.hypot(x, y), ca.OP_HYPOT, (-3, 3), (-3, 3)),
    "lt": (x < y, ca.OP_LT, (-3, 3), (-3, 3)),
    "le": (x <= y, ca.OP_LE, (-3, 3), (-3, 3)),
    "eq": (x == y, ca.OP_EQ, (-3, 3), (-3, 3)),
    "ne": (x != y, ca.OP_NE, (-3, 3), (-3, 3)),
    "not": (ca.logic_not(x < y), ca.OP_NOT, (-3, 3), (-3, 3)),
    "and": (ca.logic_and(x < 1, y < 1), ca.OP_AND, (-3, 3), (-3, 3)),
    "or": (ca.logic_or(x < 1, y < 1), ca.OP_OR, (-3, 3), (-3, 3)),
    "if_else_zero": (ca.if_else(x < y, ca.sin(x), ca.cos(y)), ca.OP_IF_ELSE_ZERO, (-3, 3),
                     (-3, 3)),
}


def _ops(function):
    return {function.instruction_id(k) for k in range(function.n_instructions())}


def test_every_rule_is_tested():
    """Each op with an interval rule has a case here (assign does not occur in SX graphs)."""
    covered = {ca.Function("f", [x, y], [expr]).instruction_id(k)
               for expr, *_ in CASES.values()
               for k in range(ca.Function("f", [x, y], [expr]).n_instructions())}
    names = {getattr(ca, n): n[3:].lower() for n in dir(ca) if n.startswith("OP_")}
    untested = set(supported_ops()) - {names[o] for o in covered} - {"assign"}
    assert not untested


@pytest.mark.parametrize("name", list(CASES))
@settings(max_examples=25)
@given(data=st.data())
def test_op_encloses_sampled_values(name, data):
    expr, code, (xl, xh), (yl, yh) = CASES[name]
    f = ca.Function("f", [x, y], [expr])
    assert code in _ops(f)
    fi = IntervalFunction(f)
    a, b = sorted(data.draw(st.tuples(st.floats(xl, xh), st.floats(xl, xh))))
    p, q = sorted(data.draw(st.tuples(st.floats(yl, yh), st.floats(yl, yh))))
    ball = fi([[interval(a, b)], [interval(p, q)]])[0][0]
    xs = np.r_[a, b, np.linspace(a, b, 9)]
    ys = np.r_[p, q, np.linspace(p, q, 9)]
    X, Y = np.meshgrid(xs, ys)
    values = np.asarray(f(X.ravel()[None, :], Y.ravel()[None, :])).ravel()
    values = values[np.isfinite(values)]
    assert np.all(values >= lower(ball)) and np.all(values <= upper(ball)), (a, b, p, q)


def test_comparisons_decide_when_they_can():
    f = IntervalFunction(ca.Function("f", [x, y], [x < y, x == y]))
    lt, eq = f([[interval(0, 1)], [interval(2, 3)]])
    assert lower(lt[0]) == upper(lt[0]) == 1 and lower(eq[0]) == upper(eq[0]) == 0
    lt, _ = f([[interval(0, 2.5)], [interval(2, 3)]])
    assert lower(lt[0]) <= 0 and upper(lt[0]) >= 1     # undecided: [0, 1]


def test_square_of_a_ball_about_zero_is_not_negative():
    f = IntervalFunction(ca.Function("f", [x, y], [x ** 2, x ** y]))
    sq, pw = f([[interval(-1, 2)], [interval(2, 2)]])
    assert lower(sq[0]) >= -1e-9 and lower(pw[0]) >= -1e-9
    assert 4 <= upper(sq[0]) <= 4 * (1 + 2**-26)   # a ball's radius carries 30 bits


def test_unknown_op_is_named():
    f = ca.Function("f", [x], [ca.floor(x)])
    with pytest.raises(Exception, match="floor"):
        IntervalFunction(f)


def test_lower_and_upper_round_outwards():
    arb = flint_arb()
    third = arb(1) / 3
    assert lower(third) <= 1 / 3 <= upper(third)
    assert arb(lower(third)) <= third and arb(upper(third)) >= third


@settings(max_examples=15)
@given(point=operating_points(), rel=st.floats(1e-4, 0.05), seed=st.integers(0, 2**31))
def test_model_graph_encloses_sampled_values(model, point, rel, seed):
    """kitune's own graph (the certificate's coefficients of random actuators, with inertia and
    viscous friction varied) is enclosed over random boxes; the op codes are all known."""
    params, theta = point
    fn = model.function(["a2", "a1", "a0", "k_lim_gravity", "stiffness_eff"],
                        ["inertia", "viscous"])
    z = ca.SX.sym("z", 3)
    out = ca.vertcat(*fn(z[0], 0.5, 1.0, params.vector(), np.ones(4), z[1:]))
    enclosure = BoxEnclosure(z, out)
    centre = np.array([theta, params.dynamics.inertia, params.dynamics.viscous])
    box = [(v * (1 - rel), v * (1 + rel)) for v in centre]
    values = enclosure(box).values
    rng = np.random.default_rng(seed)
    pts = np.array([[rng.uniform(lo, hi) for lo, hi in box] for _ in range(40)] + [
        [lo for lo, _ in box], [hi for _, hi in box]]).T
    sampled = np.asarray(ca.Function("g", [z], [out])(pts))
    for i, ball in enumerate(values):
        assert np.all(sampled[i] >= lower(ball)) and np.all(sampled[i] <= upper(ball))


def test_widths_shrink_with_the_box(model, params):
    """The direct ∩ mean-value enclosure's excess over the sampled range shrinks faster than
    the box (quadratically for the mean-value form), and its width linearly."""
    fn = model.function(["k_lim_gravity", "a1"], ["inertia"])
    z = ca.SX.sym("z", 2)
    out = ca.vertcat(*fn(z[0], 0.5, 1.0, params.vector(), np.ones(4), z[1:]))
    enclosure = BoxEnclosure(z, out)
    point = ca.Function("g", [z], [out])
    centre = np.array([math.radians(70), 0.1])
    widths, excess = [], []
    for h in (1e-2, 2.5e-3, 6.25e-4):
        box = [(v * (1 - h), v * (1 + h)) for v in centre]
        ball = enclosure(box).values[0]
        grid = np.array(np.meshgrid(*[np.linspace(lo, hi, 21) for lo, hi in box])).reshape(2, -1)
        sampled = np.asarray(point(grid))[0]
        widths.append(upper(ball) - lower(ball))
        excess.append((upper(ball) - lower(ball)) - (sampled.max() - sampled.min()))
    assert widths[1] / widths[0] <= 0.25 * 1.05 and widths[2] / widths[1] <= 0.25 * 1.05
    assert excess[1] / excess[0] <= 0.25 ** 1.5 and excess[2] / excess[1] <= 0.25 ** 1.5


def test_missing_flint_is_a_clear_error(monkeypatch):
    import sys
    monkeypatch.setitem(sys.modules, "flint", None)
    with pytest.raises(MissingDependencyError, match=r"kitune\[certify\]"):
        flint_arb()
