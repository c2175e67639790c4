"""The CasADi model: AD derivatives, Jacobian, cubic, Routh bound, vectorised evaluation."""

import functools
import shutil

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings

from kitune.symbolic import PARAM_NAMES, ModelFrozenError, param_matrix, preset
from kitune.symbolic.statics import reachable_range
from tests.strategies import actuators, angle_grid, operating_points

ANGLES_DEG = [5.0, 30.0, 60.0, 90.0, 110.0, 140.0]
PRESETS = ["bonnaud2015-fig4", "bonnaud2015-fig6", "bonnaud2015-rig"]


_SYMPY_NAMES = ("a b r l0_b f_max_b eps_max_b l0_t f_max_t eps_max_t mass l_g gravity mount "
                "payload_mass payload_distance h_a h_b count_b count_t r0_b alpha0_b k_end_b "
                "r0_t alpha0_t k_end_t p_max").split()


@functools.cache
def _sympy_model(law_b, law_t):
    """T(θ, u) typed from docs/model.md (offsets, either force law, muscles in parallel),
    f = ∂T/∂u and g = T(u = 0) taken by sympy, and f', g', S, S_eff differentiated by sympy."""
    th, u = sp.Symbol("theta"), sp.Symbol("u")
    (a, b, r, l0b, fb, eb, l0t, ft, et, M, lg, grav, phi, m, lp, ha, hb, nb, nt, r0b, a0b, kb,
     r0t, a0t, kt, pmax) = sp.symbols(_SYMPY_NAMES)
    L = sp.sqrt(a**2 + b**2 + ha**2 + hb**2 + 2 * (a * b - ha * hb) * sp.cos(th)
                - 2 * (a * hb + b * ha) * sp.sin(th))
    L0 = sp.sqrt((a + b)**2 + (hb - ha)**2)
    d = (a * b * sp.sin(th) + (a * hb + b * ha) * sp.cos(th) - ha * hb * sp.sin(th)) / L
    eps_b, eps_t = (L0 - L) / l0b, et - r * th / l0t

    def force(law, share, eps, f_max, eps_max, r0, a0, k):
        if law == "linear":
            return share * f_max * (1 - eps / eps_max)
        return sp.pi * r0**2 * share * pmax * (3 / sp.tan(a0)**2 * (1 - k * eps)**2
                                               - 1 / sp.sin(a0)**2)
    T = (d * force(law_b, u, eps_b, fb, eb, r0b, a0b, kb) * nb
         - r * force(law_t, 1 - u, eps_t, ft, et, r0t, a0t, kt) * nt)
    f, g = sp.diff(T, u), T.subs(u, 0)
    tau = -(M * lg + m * lp) * grav * sp.sin(th + phi)
    df, dg, dtau = sp.diff(f, th), sp.diff(g, th), sp.diff(tau, th)
    S = df * g / f - dg
    S_eff = S + df * tau / f - dtau
    args = [th, u] + [sp.Symbol(n) for n in _SYMPY_NAMES]
    return sp.lambdify(args, [f, g, df, dg, S, S_eff], "numpy")


def _sympy_values(params, theta):
    p = dict(zip(PARAM_NAMES, params.vector()))
    fn = _sympy_model(params.biceps.law, params.triceps.law)
    return dict(zip(["f", "g", "df", "dg", "stiffness", "stiffness_eff"],
                    fn(theta, 0.5, *(p[n] for n in _SYMPY_NAMES))))


@pytest.mark.parametrize("name", PRESETS)
def test_ad_derivatives_match_sympy_on_presets(model, name):
    params = preset(name)
    theta = np.array(angle_grid(params, 40))
    ours = model.evaluate(["f", "g", "df", "dg", "stiffness", "stiffness_eff"], theta, params)
    ref = _sympy_values(params, theta)
    for key in ours:
        # sympy's derivative of the same formulas: agreement to rounding (1e-10 relative)
        np.testing.assert_allclose(ours[key], ref[key], rtol=1e-10, atol=1e-12, err_msg=key)


@settings(max_examples=60)
@given(operating_points())
def test_ad_derivatives_match_sympy_random(model, point):
    params, theta = point
    ours = model.evaluate(["f", "g", "df", "dg", "stiffness", "stiffness_eff"], theta, params)
    ref = _sympy_values(params, theta)
    scale = abs(ref["f"]) + abs(ref["g"]) + abs(ref["df"])
    for key in ("f", "g", "df", "dg"):
        assert abs(ours[key] - ref[key]) <= 1e-10 * scale, key
    for key in ("stiffness", "stiffness_eff"):
        np.testing.assert_allclose(ours[key], ref[key], rtol=1e-8,
                                   atol=1e-10 * (abs(ref["stiffness"]) + scale), err_msg=key)


@settings(max_examples=60)
@given(operating_points())
def test_ad_derivatives_match_central_differences(model, point):
    params, theta = point
    h = 1e-6
    fg = model.evaluate(["f", "g"], np.array([theta - h, theta + h]), params)
    ours = model.evaluate(["f", "g", "df", "dg"], theta, params)
    for key, dkey in (("f", "df"), ("g", "dg")):
        fd = (fg[key][1] - fg[key][0]) / (2 * h)
        # truncation ~h², rounding ~1e-16·|f|/h: 1e-7 relative to the function's scale
        scale = abs(ours["f"]) + abs(ours[dkey]) + 1e-3
        assert abs(ours[dkey] - fd) <= 1e-7 * scale, dkey


@pytest.mark.parametrize("theta_deg", ANGLES_DEG, ids=lambda a: f"theta={a:g}deg")
def test_jacobian_matches_central_differences(model, params, theta_deg):
    theta = np.deg2rad(theta_deg)
    k_i = 7.0
    p = params.vector()
    rhs = model.functions["rhs"]
    u_eq = model.evaluate("u_eq_gravity", theta, params)
    x0 = np.array([theta, 0.0, u_eq])
    jac = model.evaluate("jacobian", theta, params, k_i=k_i)
    h = 5e-7
    fd = np.empty((3, 3))
    for j in range(3):
        dx = np.zeros(3)
        dx[j] = h
        plus = rhs(x0 + dx, theta, k_i, p, 0.0).full().ravel()
        minus = rhs(x0 - dx, theta, k_i, p, 0.0).full().ravel()
        fd[:, j] = (plus - minus) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-6 * np.abs(jac).max())


def test_equilibrium_is_a_rest_point(model, params):
    theta = np.deg2rad(np.array(ANGLES_DEG))
    u_eq = model.evaluate("u_eq_gravity", theta, params)
    rhs = model.functions["rhs"]
    for th, u in zip(theta, u_eq):
        xdot = rhs([th, 0.0, u], th, 3.0, params.vector(), 0.0).full().ravel()
        np.testing.assert_allclose(xdot, 0.0, atol=1e-12)


@settings(max_examples=60)
@given(operating_points(), )
def test_coefficients_are_the_normalised_cubic(model, point):
    params, theta = point
    k_i = 5.0
    v = model.evaluate(["coeffs", "inertia_total", "stiffness_eff", "f"], theta, params, k_i=k_i)
    inertia = v["inertia_total"]
    expected = np.array([params.dynamics.viscous, v["stiffness_eff"], k_i * v["f"]]) / inertia
    np.testing.assert_allclose(v["coeffs"][:, 0], expected, rtol=1e-9,
                               atol=1e-9 * np.abs(expected).max())


@settings(max_examples=60)
@given(operating_points())
def test_jacobian_eigenvalues_are_the_cubic_roots(model, point):
    params, theta = point
    k_i = 3.0
    v = model.evaluate(["jacobian", "coeffs"], theta, params, k_i=k_i)
    eig = np.sort_complex(np.linalg.eigvals(v["jacobian"]))
    roots = np.sort_complex(np.roots(np.r_[1.0, v["coeffs"][:, 0]]))
    scale = np.abs(roots).max()
    np.testing.assert_allclose(eig, roots, atol=1e-7 * scale)


@settings(max_examples=100)
@given(operating_points())
def test_routh_bound_separates_stable_from_unstable(model, point):
    params, theta = point
    k_lim = model.evaluate("k_lim_gravity", theta, params)
    if k_lim <= 0:  # no positive gain stabilises: every k_I leaves a pole in the right half
        for k_i in (1e-3, 1.0, 1e3):
            jac = model.evaluate("jacobian", theta, params, k_i=k_i)
            assert np.linalg.eigvals(jac).real.max() >= -1e-12
        return
    for factor, stable in ((0.99, True), (1.01, False)):
        jac = model.evaluate("jacobian", theta, params, k_i=factor * k_lim)
        re_max = np.linalg.eigvals(jac).real.max()
        assert (re_max < 0) == stable, (factor, re_max)


@settings(max_examples=40)
@given(actuators(gravity=0.0))
def test_k_lim_without_gravity_matches_formula(model, params):
    theta = np.array(angle_grid(params, 10))
    v = model.evaluate(["k_lim", "k_lim_gravity", "stiffness", "f", "inertia_total"], theta, params)
    formula = params.dynamics.viscous * v["stiffness"] / (v["inertia_total"] * v["f"])
    np.testing.assert_allclose(v["k_lim"], formula, rtol=1e-9)
    np.testing.assert_allclose(v["k_lim_gravity"], v["k_lim"], rtol=1e-12)


def test_torque_is_affine_in_u(model, params):
    theta = np.deg2rad(np.linspace(10, 140, 14))
    v = model.evaluate(["f", "g"], theta, params)
    for u in (0.0, 0.3, 1.0):
        torque = model.evaluate("torque", theta, params, u=u)
        np.testing.assert_allclose(torque, v["f"] * u + v["g"], rtol=1e-12, atol=1e-12)


def test_paper_zero_angle(model):
    for name in ("bonnaud2015-fig4", "bonnaud2015-fig6"):
        v = model.evaluate(["f", "g"], 0.0, preset(name))
        assert v["f"] == 0.0 and v["g"] == 0.0
    # the rig's hook offsets: the biceps pulls at full extension (the paper's explanation)
    assert model.evaluate("f", 0.0, preset("bonnaud2015-rig")) > 0


def test_paper_fig4_peak_torque(model):
    params = preset("bonnaud2015-fig4")
    theta = np.deg2rad(np.linspace(0.0, 180.0, 3601))
    torque = model.evaluate("torque", theta, params, u=1.0)
    k = int(np.argmax(torque))
    assert 30.0 <= torque[k] <= 35.0  # paper Fig. 4: 0-35 N m scale at u = 1
    assert 60.0 <= np.rad2deg(theta[k]) <= 80.0  # "near 70 deg"


def test_gravity_torque_with_mount_and_payload(model, params):
    # closed form M g l_G sin(θ + φ) with a tip load m at l_p: (M l_G + m l_p) g
    from dataclasses import replace
    p = replace(params, dynamics=replace(params.dynamics, mount_deg=90.0))
    theta = np.deg2rad([30.0, 90.0, 120.0])
    P = param_matrix(p, 3, payload_mass=0.4)
    v = model.evaluate(["tau_gravity", "inertia_total"], theta, P)
    moment = (0.5 * 0.25 + 0.4 * p.payload.distance) * 9.81
    np.testing.assert_allclose(v["tau_gravity"], -moment * np.cos(theta), atol=1e-12)
    np.testing.assert_allclose(v["inertia_total"], 0.045 + 0.4 * p.payload.distance**2)


@pytest.mark.parametrize("n", [1, 3, 8192, 2 * 8192 + 5])
def test_vectorised_equals_pointwise_calls(model, n):
    rng = np.random.default_rng(n)
    params = preset()
    theta = rng.uniform(0.1, 2.4, n)
    P = param_matrix(params, n, inertia=rng.uniform(0.02, 0.2, n), mass=rng.uniform(0, 1, n))
    got = model.evaluate(["k_lim_gravity", "jacobian"], theta, P, k_i=2.0, jit=False)
    fk = model.functions["k_lim_gravity"]
    fj = model.functions["jacobian"]
    for k in sorted({0, n // 2, n - 1}):
        expected = float(fk(theta[k], 1.0, 2.0, P[k], [1.0, 0.0, 0.0, 0.0]))
        assert got["k_lim_gravity"][k] == pytest.approx(expected, rel=1e-13)
        np.testing.assert_allclose(got["jacobian"][k], fj(theta[k], 2.0, P[k]).full(),
                                   rtol=1e-13, atol=1e-13)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="JIT needs gcc on the PATH")
def test_jit_path_gives_the_interpreted_numbers_bit_for_bit(model):
    """Every point quantity, compiled and interpreted, on every preset at random angles,
    controls, gains, inertias and requirements: the same bits (the rule that compiles a
    kernel once it has been used long enough relies on it)."""
    from kitune.symbolic import PRESETS as ALL_PRESETS
    from kitune.symbolic.model import POINT_QUANTITIES
    names = list(POINT_QUANTITIES)
    rng = np.random.default_rng(7)
    for name in ALL_PRESETS:
        n = 2000
        kw = dict(k_i=rng.uniform(0.01, 2.0, n), u=rng.uniform(0.0, 1.0, n),
                  vary={"inertia": rng.uniform(1e-3, 0.1, n)},
                  requirements=(2.0, 30.0, 0.1, 0.5), check=False)
        theta = rng.uniform(0.05, 2.5, n)
        a = model.evaluate(names, theta, preset(name), jit=True, **kw)
        b = model.evaluate(names, theta, preset(name), jit=False, **kw)
        for key in names:
            assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), \
                (name, key)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="JIT needs gcc on the PATH")
def test_a_kernel_interpreted_long_enough_is_compiled_and_found_by_the_next_model(
        model, params, tmp_path, monkeypatch):
    """With jit=None, a kernel runs interpreted until this model has spent _COMPILE_AFTER
    seconds on it, then compiled into the disk cache; a new model (as a new process) takes it
    from there once it has spent _LOOKUP_AFTER, without compiling; the numbers never change."""
    from kitune.symbolic import model as M
    monkeypatch.setenv("KITUNE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(M, "_LOOKUP_AFTER", 1e-9)
    monkeypatch.setattr(M, "_COMPILE_AFTER", 0.05)
    theta = np.linspace(0.1, 2.4, 1000)
    kernel = (("stiffness", "k_lim"), (), True, 1024)

    def fresh():
        return M.ActuatorModel(model.symbols, model.expressions, model.functions)

    first = fresh()
    expected = first.evaluate(["stiffness", "k_lim"], theta, params)
    calls = 1
    while not list(tmp_path.glob("*.so")):
        assert first._interpreted[kernel] is not None  # still counting
        got = first.evaluate(["stiffness", "k_lim"], theta, params)
        calls += 1
        assert all(np.array_equal(got[k], expected[k]) for k in expected)
        assert calls < 10_000
    assert first._interpreted[kernel] is None and calls > 2
    assert first._cache["map", *kernel, True].name().startswith("kitune_2q_1024")
    so = sorted(tmp_path.glob("*.so"))
    second = fresh()
    for _ in range(2):  # interpreted once, then found on disk
        got = second.evaluate(["stiffness", "k_lim"], theta, params)
        assert all(np.array_equal(got[k], expected[k]) for k in expected)
    assert second._interpreted[kernel] is None and sorted(tmp_path.glob("*.so")) == so
    assert all(np.array_equal(a, b) for a, b in zip(
        first.evaluate(["stiffness", "k_lim"], theta, params).values(), expected.values()))


@pytest.mark.skipif(shutil.which("gcc") is None, reason="JIT needs gcc on the PATH")
def test_one_long_call_changes_to_the_compiled_kernel_between_chunks(
        model, params, tmp_path, monkeypatch):
    """A single call of eight chunks (below the 10^5 points that compile at once) that passes
    _COMPILE_AFTER seconds of interpreting compiles its kernel and runs its remaining chunks
    compiled: the result is the interpreted one bit for bit."""
    from kitune.symbolic import model as M
    monkeypatch.setenv("KITUNE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(M, "_LOOKUP_AFTER", 1e-9)
    monkeypatch.setattr(M, "_COMPILE_AFTER", 1e-6)
    theta = np.linspace(0.1, 2.4, 8 * 8192)
    m = M.ActuatorModel(model.symbols, model.expressions, model.functions)
    got = m.evaluate(["stiffness", "k_lim"], theta, params)
    assert m._interpreted[("stiffness", "k_lim"), (), True, 8192] is None
    assert len(list(tmp_path.glob("*.so"))) == 1
    expected = model.evaluate(["stiffness", "k_lim"], theta, params, jit=False)
    assert all(np.array_equal(got[k], expected[k]) for k in expected)


def test_model_is_frozen(model):
    with pytest.raises(ModelFrozenError):
        model.functions = {}
    with pytest.raises(TypeError):
        model.expressions["f"] = None


def test_bad_shapes_are_refused(model, params):
    with pytest.raises(ValueError, match="params has shape"):
        model.evaluate("f", [0.1, 0.2], np.ones((2, 4)))
    with pytest.raises(ValueError, match=r"theta has shape \(2,\); expected a scalar or \(3,\)"):
        model.evaluate("torque", [0.1, 0.2], params, u=[0.1, 0.2, 0.3])


def test_reachable_range_matches_expressions(model):
    for name in PRESETS:
        params = preset(name)
        rr = reachable_range(params)
        v = model.evaluate(["eps_biceps", "eps_triceps"], rr.theta_max, params)
        if rr.limited_by == "biceps":
            assert v["eps_biceps"] == pytest.approx(params.biceps.contraction_max, rel=1e-12)
        assert v["eps_biceps"] <= params.biceps.contraction_max * (1 + 1e-12)
        assert v["eps_triceps"] >= -1e-12


def test_compiled_kernels_are_cached_on_disk(tmp_path):
    """A second process loads the compiled kernel from the cache and runs it: it needs no gcc,
    and gives the interpreted numbers."""
    import os
    import subprocess
    import sys
    code = ("import numpy as np, kitune\n"
            "from kitune.symbolic import kernels\n"
            "m = kitune.build_actuator_model(); p = kitune.preset()\n"
            "th = np.linspace(0.2, 2.4, 100_000)\n"
            "a = m.evaluate(['k_lim'], th, p, jit=True)['k_lim']\n"
            "b = m.evaluate(['k_lim'], th, p, jit=False)['k_lim']\n"
            "assert np.array_equal(a, b)\n"
            "ran = [f.class_name() for k, f in m._cache.items() if k[0] == 'map' and k[-1]]\n"
            "print(kernels.compiler_available(), ran,\n"
            "      sorted(f.name for f in kernels.cache_dir().iterdir()))\n")
    env = {**os.environ, "KITUNE_CACHE_DIR": str(tmp_path)}
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                           timeout=120, check=True).stdout.strip()
    no_gcc = {**env, "PATH": os.path.dirname(sys.executable)}  # python only
    second = subprocess.run([sys.executable, "-c", code], env=no_gcc, capture_output=True,
                            text=True, timeout=120, check=True).stdout.strip()
    files = first.split("] ", 1)[1]
    assert first.startswith("True ['External'] ") and ".so" in files
    assert second == f"False ['External'] {files}"  # loaded, not compiled again


def test_sampled_kernels_are_stored_and_loaded_bit_for_bit(tmp_path, monkeypatch):
    """A sampled kernel built once is stored; another model (a process of its own, as far as
    the cache can tell) loads it without building it and computes the same bits; a different
    structure is a file of its own, and a file that cannot be read is built again and
    replaced."""
    import numpy as np

    from kitune.symbolic import build_actuator_model, preset
    from kitune.symbolic import sampled as S
    monkeypatch.setenv("KITUNE_CACHE_DIR", str(tmp_path))
    shape = dict(delay_steps=2, fractional=True, valve=True, integrator="tustin", squarings=3,
                 expanded=False)
    built = S.sampled_kernel(build_actuator_model.__wrapped__(), **shape)
    (file,) = tmp_path.iterdir()
    real = S.sampled_polynomials

    def refuse(*args, **kwargs):
        raise AssertionError("built, not loaded")
    monkeypatch.setattr(S, "sampled_polynomials", refuse)
    loaded = S.sampled_kernel(build_actuator_model.__wrapped__(), **shape)
    theta = np.linspace(0.3, 2.3, 500)
    args = (theta, 0.3, preset("bonnaud2015-rig").vector(),
            np.vstack([np.full(theta.size, 0.06), np.zeros(theta.size)]), 0.01, 0.4, 0.02)
    for a, b in zip(built.map(theta.size)(*args), loaded.map(theta.size)(*args)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    monkeypatch.setattr(S, "sampled_polynomials", real)
    S.sampled_kernel(build_actuator_model.__wrapped__(), **{**shape, "delay_steps": 3})
    assert len(list(tmp_path.iterdir())) == 2
    file.write_bytes(b"not a function")
    rebuilt = S.sampled_kernel(build_actuator_model.__wrapped__(), **shape)
    for a, b in zip(built.map(theta.size)(*args), rebuilt.map(theta.size)(*args)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert file.read_bytes() != b"not a function"
