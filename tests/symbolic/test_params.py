"""Parameters: validation, presets, TOML loading, overrides, round trip."""

import math
import tomllib
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kitune.symbolic import (PRESETS, ActuatorError, ConfigError, Dynamics, Geometry, Muscle,
                      PhysicalRangeError, apply_overrides, load_config, params_from_dict, preset,
                      resolve_params, to_toml)
from kitune.symbolic.params import PARAM_NAMES
from kitune.symbolic.statics import reachable_range


def test_presets_exist_and_state_their_assumptions():
    assert {"bonnaud2015-fig4", "bonnaud2015-fig6", "bonnaud2015-rig"} <= set(PRESETS)
    for name, (description, _) in PRESETS.items():
        assert "0.5 kg" in description and "l_g 0.25 m" in description
        assert preset(name).name == name


def test_preset_values():
    assert preset("bonnaud2015-fig4").geometry.b == 0.05
    assert preset("bonnaud2015-fig6").geometry.b == 0.07
    rig = preset("bonnaud2015-rig")
    assert (rig.biceps.l0, rig.triceps.l0, rig.triceps.count) == (0.5, 0.33, 2)
    assert rig.biceps.law == rig.triceps.law == "mckibben"
    # the muscle's numbers are the paper's linear law's: 1000 N and eps_max 0.25 at 4 bar
    assert rig.biceps.force_max(rig.pressure.p_max_bar) == pytest.approx(1000.0, rel=1e-12)
    assert rig.biceps.contraction_max == pytest.approx(0.25, rel=1e-12)
    assert math.pi * rig.biceps.r0**2 == pytest.approx(2e-4, rel=1e-12)
    assert reachable_range(rig).theta_max_deg == pytest.approx(120.0, abs=1e-6)  # the measured


def test_default_resolution_is_fig6():
    assert resolve_params() == preset("bonnaud2015-fig6")


@pytest.mark.parametrize("cls, kwargs, match", [
    pytest.param(Geometry, dict(a=0.5, b=-0.07, r=0.025), r"geometry\.b=-0\.07 m must be positive",
                 id="negative-length"),
    pytest.param(Geometry, dict(a=0.0, b=0.07, r=0.025), r"geometry\.a=0 m must be positive",
                 id="zero-length"),
    pytest.param(Muscle, dict(l0=0.5, f_max=1000, eps_max=1.0), r"eps_max=1 is outside .*\(0, 1\)",
                 id="eps-max-one"),
    pytest.param(Muscle, dict(l0=0.5, f_max=-1, eps_max=0.25), r"f_max=-1 N must be positive",
                 id="negative-force"),
    pytest.param(Muscle, dict(l0=math.nan, f_max=1000, eps_max=0.25), r"l0=nan is not a finite",
                 id="nan"),
    pytest.param(Dynamics, dict(inertia=0.045, viscous=100, mass=0.5, l_g=0.25, gravity=-9.81),
                 r"gravity=-9\.81 m/s\^2 is outside", id="negative-gravity"),
    pytest.param(Dynamics, dict(inertia=math.inf, viscous=100, mass=0.5, l_g=0.25),
                 r"inertia=inf is not a finite", id="inf"),
])
def test_dataclass_validation(cls, kwargs, match):
    with pytest.raises(PhysicalRangeError, match=match):
        cls(**kwargs)


def test_biceps_must_fit_between_a_and_b():
    p = preset()
    with pytest.raises(PhysicalRangeError, match=r"biceps\.l0=0\.6 m must not exceed .* 0\.57 m"):
        replace(p, biceps=replace(p.biceps, l0=0.6))


def test_vector_order():
    v = preset().vector(payload_mass=0.3)
    assert len(v) == len(PARAM_NAMES)
    assert v[PARAM_NAMES.index("b")] == 0.07
    assert v[PARAM_NAMES.index("payload_mass")] == 0.3


def test_config_from_preset_with_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('preset = "bonnaud2015-fig6"\n[geometry]\nb = 0.06\n[dynamics]\nmass = 1\n')
    p = load_config(path, ["dynamics.viscous=0.5"])
    assert (p.geometry.b, p.dynamics.mass, p.dynamics.viscous) == (0.06, 1.0, 0.5)
    assert p.geometry.a == 0.5


@pytest.mark.parametrize("text, match", [
    pytest.param('preset = "bonnaud2015-fig6"\n[geometri]\na = 1\n',
                 r"unknown section \[geometri\]; did you mean 'geometry'", id="section-typo"),
    pytest.param('preset = "bonnaud2015-fig6"\n[dynamics]\nviscus = 1\n',
                 r"unknown key dynamics\.viscus; did you mean 'viscous'", id="key-typo"),
    pytest.param('preset = "bonnaud2015-fig6"\n[geometry]\nb = "x"\n',
                 r"geometry\.b='x' must be a number", id="wrong-type"),
    pytest.param('preset = "bonnaud2015-fig6"\n[geometry]\nb = true\n',
                 r"geometry\.b=True must be a number", id="bool"),
    pytest.param('preset = "bonnaud2015-fig5"\n', r"did you mean 'bonnaud2015-fig6'",
                 id="preset-typo"),
    pytest.param('[geometry]\na = 0.5\nb = 0.07\nr = 0.025\n', r"section \[biceps\] is missing",
                 id="missing-section"),
    pytest.param('preset = "bonnaud2015-fig6"\ngeometry = 3\n', r"'geometry' must be a section",
                 id="not-a-table"),
    pytest.param('preset = "bonnaud2015-fig6"\n[geometry\n', r"not valid TOML", id="syntax"),
])
def test_bad_config_files(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_config(path)


@pytest.mark.parametrize("override, match", [
    ("dynamics.visc=1", r"unknown key dynamics\.visc; did you mean 'viscous'"),
    ("dynamic.viscous=1", r"unknown section 'dynamic'; did you mean 'dynamics'"),
    ("viscous", r"expected section\.key=value"),
    ("geometry.b=", r"expected section\.key=value"),
])
def test_bad_overrides(override, match):
    with pytest.raises(ConfigError, match=match):
        resolve_params(overrides=[override])


def test_override_value_is_validated():
    with pytest.raises(PhysicalRangeError, match=r"geometry\.b=-0\.07 m must be positive"):
        apply_overrides(preset(), ["geometry.b=-0.07"])


def test_preset_and_config_together_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="not both"):
        resolve_params("bonnaud2015-fig6", tmp_path / "x.toml")


@pytest.mark.parametrize("name", list(PRESETS))
def test_toml_round_trip(tmp_path, name):
    p = apply_overrides(preset(name), ["pressure.p_max_bar=4", "dynamics.viscous=0.123456789"])
    path = tmp_path / "p.toml"
    path.write_text(to_toml(p))
    assert load_config(path) == p


def test_a_written_config_is_fitted_to_the_joint_again(tmp_path):
    """The rig reaches 120 deg; its preset's joint range 20-140 deg is fitted to it. Written
    by to_toml and read back, the range is fitted again (not refused as written), while an end
    the user gave stays as given."""
    from kitune.tuning.design import tuning_domain
    rig = preset("bonnaud2015-rig")
    path = tmp_path / "rig.toml"
    path.write_text(to_toml(rig))
    back = load_config(path)
    assert back.tuning == rig.tuning and "tuning.theta_max_deg" not in back.explicit
    assert tuning_domain(back) == tuning_domain(rig)
    given = apply_overrides(rig, {"tuning.theta_max_deg": 100.0})
    path.write_text(to_toml(given))
    assert "\ntheta_max_deg" in path.read_text() and "\n# theta_min_deg" in path.read_text()
    back = load_config(path)
    assert back.tuning.theta_max_deg == 100.0 and "tuning.theta_max_deg" in back.explicit


_VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10),
                    st.text(max_size=5), st.booleans(), st.lists(st.integers(), max_size=2))
_KEYS = st.sampled_from(["a", "b", "r", "l0", "f_max", "eps_max", "inertia", "viscous", "mass",
                         "l_g", "gravity", "mount_deg", "mass_max", "distance", "zz",
                         "theta_min_deg", "theta_max_deg", "gain_margin", "p_max_bar",
                         "h_a", "h_b", "count", "law", "r0", "alpha0_deg", "k_end"])
_SECTION_NAMES = st.sampled_from(["geometry", "biceps", "triceps", "dynamics", "payload",
                                  "tuning", "pressure", "controller", "extra"])
_DOCS = st.dictionaries(_SECTION_NAMES, st.dictionaries(_KEYS, _VALUES, max_size=4), max_size=4)


@settings(max_examples=300)
@given(_DOCS, st.booleans())
def test_fuzzed_documents_give_clean_errors_or_valid_params(doc, with_preset):
    if with_preset:
        doc = {"preset": "bonnaud2015-fig6", **doc}
    try:
        p = params_from_dict(doc)
    except ActuatorError as err:
        assert str(err)
        return
    assert all(math.isfinite(v) for v in p.vector())
    assert p.biceps.l0 <= p.geometry.a + p.geometry.b


@settings(max_examples=100)
@given(st.text(max_size=60))
def test_fuzzed_toml_text_gives_clean_errors(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "f.toml"
    path.write_text(text, encoding="utf-8")
    try:
        load_config(path)
    except ActuatorError:
        pass


def test_show_output_is_valid_toml():
    doc = tomllib.loads(to_toml(preset()))
    assert doc["geometry"]["b"] == 0.07 and doc["name"] == "bonnaud2015-fig6"
