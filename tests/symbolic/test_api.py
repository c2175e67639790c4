"""The Python API checks what the CLI checks: evaluate's inputs, scalars, TOML names."""

import math

import numpy as np
import pytest

from kitune.symbolic import PhysicalRangeError, UnknownQuantityError, apply_overrides, \
    load_config, preset, resolve_params
from kitune.symbolic import ConfigError
from kitune.symbolic.statics import reachable_range


def test_scalar_angle_gives_scalars(model, params):
    k = model.evaluate("k_lim", 1.0, params)
    assert np.ndim(k) == 0
    assert k == model.evaluate("k_lim", [1.0], params)[0]
    assert model.evaluate("jacobian", 1.0, params).shape == (3, 3)


@pytest.mark.parametrize("kwargs, match", [
    (dict(theta=3.0), r"theta=3 rad is outside the reachable range \[0, 2\.5"),
    (dict(theta=math.nan), r"theta=nan is not a finite number"),
    (dict(theta=1.0, u=1.5), r"u=1\.5 is outside the activation range \[0, 1\]"),
    (dict(theta=1.0, k_i=-1.0), r"k_i=-1 1/\(rad s\) is outside"),
])
def test_evaluate_checks_its_inputs(model, params, kwargs, match):
    theta = kwargs.pop("theta")
    with pytest.raises(PhysicalRangeError, match=match):
        model.evaluate("torque", theta, params, **kwargs)


def test_check_false_skips_the_check(model, params):
    beyond = reachable_range(params).theta_max + 0.3
    assert np.isfinite(model.evaluate("k_lim", beyond, params, check=False))


def test_vary_takes_the_toml_names_in_their_units(model, params):
    theta = np.deg2rad([30.0, 60.0, 90.0])
    by_toml = model.evaluate("k_lim_gravity", theta, params,
                             vary={"dynamics.mount_deg": [90.0, 45.0, 0.0], "biceps.l0": 0.45})
    by_si = model.evaluate("k_lim_gravity", theta, params,
                           vary={"mount": np.deg2rad([90.0, 45.0, 0.0]), "l0_b": 0.45})
    np.testing.assert_array_equal(by_toml, by_si)
    one = apply_overrides(params, {"dynamics.mount_deg": 45.0, "biceps.l0": 0.45})
    assert by_toml[1] == pytest.approx(model.evaluate("k_lim_gravity", theta[1], one), rel=1e-14)
    with pytest.raises(UnknownQuantityError, match=r"unknown parameter 'biceps\.l1'.*TOML names"):
        model.evaluate("k_lim", theta, params, vary={"biceps.l1": 0.4})


def test_apply_overrides_takes_a_mapping_of_python_values():
    a = apply_overrides(preset(), {"dynamics.viscous": 0.5, "geometry.b": 0.06})
    b = apply_overrides(preset(), ["dynamics.viscous=0.5", "geometry.b=0.06"])
    assert a == b and a.explicit == b.explicit == {"dynamics.viscous", "geometry.b"}


def test_a_config_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes("\ufeffpreset = \"bonnaud2015-fig6\"\n[geometry]\nb = 0.06\n".encode())
    params = load_config(path)
    assert params.geometry.b == 0.06 and params.explicit == {"geometry.b"}


def test_set_preset_is_refused():
    with pytest.raises(ConfigError, match=r"overrides preset=.*preset_name"):
        resolve_params(None, None, ["preset=bonnaud2015-fig4"])


def test_what_the_user_wrote_is_known():
    assert preset().explicit == frozenset()
    p = resolve_params("bonnaud2015-rig", None, ["tuning.theta_max_deg=120"])
    assert p.explicit == {"tuning.theta_max_deg"}
    assert p.inertia_max() == (0.225, None)
    heavy = resolve_params(None, None, ["dynamics.inertia=0.5"])
    value, note = heavy.inertia_max()
    assert value == pytest.approx(2.5) and "5 × dynamics.inertia" in note
