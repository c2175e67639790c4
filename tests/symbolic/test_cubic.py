"""The CasADi cubic solver against numpy's companion-matrix roots, including spread roots."""

import casadi as ca
import numpy as np
import pytest

from kitune.symbolic.cubic import cubic_roots

_b, _c, _d = ca.SX.sym("b"), ca.SX.sym("c"), ca.SX.sym("d")
_re, _im = cubic_roots(_b, _c, _d)
ROOTS = ca.Function("roots", [_b, _c, _d], [ca.vertcat(*_re), ca.vertcat(*_im)])


def _ours(b, c, d):
    re, im = (v.full().ravel() for v in ROOTS(b, c, d))
    return np.sort_complex(re + 1j * im)


def _from_roots(r):
    b, c, d = np.real(np.poly(r))[1:]
    return b, c, d


@pytest.mark.parametrize("roots", [
    pytest.param([-1.0, -2.0, -3.0], id="three-real"),
    pytest.param([-2222.0, -0.02 + 0.7j, -0.02 - 0.7j], id="stiff-joint"),
    pytest.param([-1e6, -1e-3, -2e-3], id="spread-real"),
    pytest.param([0.5, -0.1 + 3j, -0.1 - 3j], id="unstable-pair"),
    pytest.param([-5.0, -5.0, -1.0], id="double"),
    pytest.param([-1.0, 1.0, 0.0], id="zero-root"),
])
def test_known_roots(roots):
    b, c, d = _from_roots(np.array(roots, dtype=complex))
    expected = np.sort_complex(np.array(roots, dtype=complex))
    got = _ours(b, c, d)
    scale = np.abs(expected).max()
    # each root to a relative accuracy of its own size, or 1e-7 of the largest (double roots)
    err = np.abs(got - expected)
    assert np.all(err <= 1e-9 * np.abs(expected) + 1e-7 * scale), (got, expected)


def test_random_cubics_against_numpy():
    rng = np.random.default_rng(11)
    for _ in range(2000):
        b, c, d = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 4, size=3)
        got = _ours(b, c, d)
        ref = np.sort_complex(np.roots([1.0, b, c, d]))
        # residual test: both solutions satisfy the cubic to rounding of its largest term
        for z in got:
            terms = np.abs([z**3, b * z**2, c * z, d])
            assert abs(z**3 + b * z**2 + c * z + d) <= 1e-9 * terms.max() + 1e-300
        np.testing.assert_allclose(np.sort(np.abs(got)), np.sort(np.abs(ref)), rtol=1e-5,
                                   atol=1e-9 * np.abs(ref).max())
