"""Root loci: python-control's loci cross the imaginary axis at the Routh bound."""

import math

import numpy as np
import pytest

from kitune.symbolic import apply_overrides, preset
from tests.strategies import angle_grid
from kitune.tuning.analysis import root_locus_sweep


@pytest.mark.parametrize("name", ["bonnaud2015-fig4", "bonnaud2015-fig6", "bonnaud2015-rig"])
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_loci_cross_at_k_lim(model, name, gravity):
    params = apply_overrides(preset(name), [f"dynamics.gravity={gravity}"])
    theta = np.array(angle_grid(params, 6))
    sweep = root_locus_sweep(model, params, theta, k_i=1.0)
    assert not sweep.unstable_for_all.any()
    np.testing.assert_allclose(sweep.k_cross, sweep.k_lim, rtol=0.01)
    # the loci start at the open-loop poles (k = 0) and reach 3·k_lim
    np.testing.assert_allclose(sweep.gains[:, -1], 3 * sweep.k_lim, rtol=1e-12)
    assert np.all(sweep.gains[:, 0] == 0)


def test_marked_poles_are_the_closed_loop_poles(model, params):
    theta = np.deg2rad([40.0, 100.0])
    sweep = root_locus_sweep(model, params, theta, k_i=7.0)
    for j, th in enumerate(theta):
        coeffs = model.evaluate("coeffs", th, params, k_i=7.0)[:, 0]
        ref = np.sort_complex(np.roots(np.r_[1.0, coeffs]))
        np.testing.assert_allclose(np.sort_complex(sweep.marked[j]), ref, rtol=1e-9)


def test_unstable_angles_never_cross(model):
    params = apply_overrides(preset(), ["dynamics.mount_deg=90", "dynamics.mass=3"])
    theta = np.deg2rad([5.0, 15.0, 30.0])
    sweep = root_locus_sweep(model, params, theta, k_i=1.0)
    assert sweep.unstable_for_all.all() and np.isnan(sweep.k_cross).all()
    # every gain on every locus leaves a pole in the right half plane
    assert np.all(sweep.loci.real.max(axis=2)[:, 1:] > 0)


def test_breakaway_points_and_crossings(model):
    """Where the poles meet, the characteristic polynomial and its derivative vanish, the pair
    is real just below the break-away gain and complex just above (numpy's roots); the
    imaginary-axis crossing is a root of the cubic at k_lim; the gains are dense there."""
    params = preset("bonnaud2015-fig6")
    theta = np.deg2rad([30.0, 90.0])
    sweep = root_locus_sweep(model, params, theta)
    v = model.evaluate(["coeffs", "b0"], theta, params)
    for j in range(theta.size):
        a2, a1, _ = v["coeffs"][j, :, 0]
        b0 = v["b0"][j]
        assert len(sweep.breakaway[j]) == 1
        k_b, s_b = sweep.breakaway[j][0]
        poly = [1.0, a2, a1, k_b * b0]
        scale = abs(a1 * s_b)
        assert abs(np.polyval(poly, s_b)) <= 1e-9 * scale
        assert abs(np.polyval(np.polyder(poly), s_b)) <= 1e-9 * a1
        below = np.roots([1.0, a2, a1, 0.999 * k_b * b0])
        above = np.roots([1.0, a2, a1, 1.001 * k_b * b0])
        assert np.all(np.abs(below.imag) < 1e-12 * np.abs(below).max())
        assert np.abs(above.imag).max() > 0
        (k_c, w_c), = sweep.crossings[j]
        assert k_c == pytest.approx(sweep.k_lim[j], rel=1e-10)
        assert abs(np.polyval([1.0, a2, a1, k_c * b0], 1j * w_c)) <= 1e-9 * abs(a1 * w_c)
        near = np.sum(np.abs(sweep.gains[j] / k_b - 1) < 0.01)
        assert near >= 20 and math.isclose(w_c, math.sqrt(a1))
