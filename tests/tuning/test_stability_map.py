"""Stability maps: boundaries against k_lim, requirement fields re-checked with python-control."""

import control as ct
import numpy as np
import pytest

from kitune.symbolic import PhysicalRangeError, apply_overrides, preset
from kitune.tuning.maps import theta_inertia_map, theta_k_map, theta_payload_map


def test_theta_k_boundary_is_k_lim(model, params):
    theta = np.deg2rad(np.linspace(10, 140, 27))
    k = np.geomspace(1e-2, 1e4, 97)
    smap = theta_k_map(model, params, theta, k)
    expected = k[None, :] < smap.lines["k_lim_gravity"][:, None]
    # only points whose gain is within 1e-9 of the bound could legitimately differ
    close = np.abs(k[None, :] / smap.lines["k_lim_gravity"][:, None] - 1) < 1e-9
    assert np.array_equal((smap.fields["stable"] > 0.5)[~close], expected[~close])
    assert smap.shape == (27, 97) and smap.y.log


def _margins_pc(model, params, theta, k_i, vary):
    v = model.evaluate(["coeffs", "b0"], theta, params, vary=vary)
    a2, a1, _ = v["coeffs"][:, 0]
    gm, pm, *_ = ct.stability_margins(ct.tf([k_i * v["b0"]], [1, a2, a1, 0]))
    return gm, pm


@pytest.mark.parametrize("kind", ["theta-inertia", "theta-payload"])
def test_k_max_meets_the_requirements_when_rechecked(model, params, kind):
    theta = np.deg2rad(np.linspace(20, 140, 31))
    G, P = 2.0, 30.0
    if kind == "theta-inertia":
        y = np.linspace(0.045, 0.225, 17)
        smap = theta_inertia_map(model, params, theta, y, gain_margin=G, phase_margin_deg=P)
        key = "inertia"
    else:
        y = np.linspace(0.0, 0.8, 17)
        smap = theta_payload_map(model, params, theta, y, gain_margin=G, phase_margin_deg=P)
        key = "payload_mass"
    rng = np.random.default_rng(3)
    for _ in range(40):
        i, j = rng.integers(theta.size), rng.integers(y.size)
        k_max = smap.fields["k_max"][i, j]
        vary = {key: y[j]}
        gm, pm = _margins_pc(model, params, theta[i], 0.999 * k_max, vary)
        assert gm >= G and pm >= P
        gm, pm = _margins_pc(model, params, theta[i], 1.01 * k_max, vary)
        assert gm < G or pm < P  # the bound is tight


def test_gravity_variants_differ_and_agree_without_gravity(model, params):
    theta = np.deg2rad(np.linspace(20, 140, 7))
    I = np.linspace(0.045, 0.1, 3)
    smap = theta_inertia_map(model, params, theta, I)
    assert not np.allclose(smap.fields["k_max"], smap.fields["k_max_no_gravity"])
    flat = theta_inertia_map(model, apply_overrides(params, ["dynamics.gravity=0"]), theta, I)
    np.testing.assert_allclose(flat.fields["k_max"], smap.fields["k_max_no_gravity"], rtol=1e-12)
    np.testing.assert_allclose(flat.fields["k_lim_gravity"], flat.fields["k_lim"], rtol=1e-12)


def test_unstable_region_shows_in_maps(model):
    params = apply_overrides(preset(), ["dynamics.mount_deg=90", "dynamics.mass=3"])
    theta = np.deg2rad([5.0, 15.0, 120.0])
    smap = theta_payload_map(model, params, theta, np.linspace(0, 0.4, 3))
    unstable = smap.fields["unstable_for_all"]
    assert unstable[:2].all() and not unstable[2].any()
    assert np.all(smap.fields["k_max"][:2] == 0)
    kmap = theta_k_map(model, params, theta, np.geomspace(1e-4, 1e3, 8))
    assert not kmap.fields["stable"][:2].any()


def test_long_format_rows(model, params):
    smap = theta_k_map(model, params, np.deg2rad([30.0, 60.0]), [0.1, 1.0, 10.0])
    header, rows = smap.to_rows()
    assert header[:2] == ["theta_deg", "k_i"] and rows.shape == (6, 2 + len(smap.fields))
    np.testing.assert_allclose(rows[:3, 0], 30.0)
    np.testing.assert_allclose(rows[:3, 1], [0.1, 1.0, 10.0])


def test_grid_limit(model, params):
    with pytest.raises(PhysicalRangeError, match=r"more than the limit of 1e7"):
        theta_k_map(model, params, np.linspace(0.1, 2, 4000), np.geomspace(1, 10, 4000))
