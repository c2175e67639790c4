"""Root loci: python-control's loci cross the imaginary axis at the Routh bound."""

import numpy as np
import pytest

from kitune.symbolic import apply_overrides, preset
from tests.strategies import angle_grid
from kitune.tuning.rlocus import root_locus_sweep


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
