"""Every row of the parameter schema through every consumer: ``--set`` with ``show`` and the read
back, ``vary=``, ``fit --free``, ``tune --uncertain`` and ``certify --uncertain``, on a linear
and a McKibben joint. Each ends with exit 0 or with one clear message naming the parameter —
never an internal error (the KeyError ``certify --uncertain biceps.alpha0_deg`` used to end in)."""

import contextlib
import io

import numpy as np
import pytest

from kitune.reports.cli import main
from kitune.symbolic import ActuatorError, build_actuator_model, preset
from kitune.symbolic.params import SCHEMA, apply_overrides
from kitune.symbolic.statics import reachable_range

ROWS = [row for row in SCHEMA if row.toml]
JOINTS = ("bonnaud2015-fig6", "bonnaud2015-rig")
_IDS = {"ids": lambda r: r.key}


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _current(row, params):
    return getattr(getattr(params, row.section), row.name)


def _value(row, params):
    """A valid value other than the current one: 2 % off it, or just inside the range."""
    if row.choices:
        return next(c for c in row.choices if c != _current(row, params))
    lo, hi = row.bounds()
    current = _current(row, params) or 0.0
    if row.whole:
        return current + 1 if current + 1 <= hi else current - 1
    if current:
        return current * 1.02 if lo <= current * 1.02 <= hi else current * 0.98
    lo = max(lo, 0.0)
    return lo + 0.01 * min(hi - lo, 1.0)


def _interval(row, params):
    """LO:HI around the current value (1 %), inside the range."""
    lo, hi = row.bounds()
    c = _current(row, params)
    c = _value(row, params) if not c else c
    a, b = sorted((c * 0.99, c * 1.01)) if c else (0.0, 0.01)
    return f"{max(a, lo):.12g}:{min(b, hi):.12g}"


def _clear(code, err, row, prog):
    """Exit 0, or exit 2 with one or two lines from the command, naming the parameter."""
    assert code in (0, 2), (row.key, err)
    assert "internal error" not in err and "Traceback" not in err, err
    if code == 2:
        lines = err.strip().splitlines()
        assert 1 <= len(lines) <= 2 and lines[0].startswith(f"kitune {prog}: error: "), err
        assert row.key in err or row.name in err, err


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("row", ROWS, **_IDS)
def test_set_then_show_reads_back(row, joint, tmp_path):
    params = preset(joint)
    value = _value(row, params)
    text = f'"{value}"' if row.choices else repr(value)
    code, out, err = _run(["show", "--preset", joint, "--set", f"{row.key}={text}"])
    _clear(code, err, row, "show")
    if code:
        return
    path = tmp_path / "shown.toml"
    path.write_text(out)
    code, again, err = _run(["show", "--config", str(path)])
    assert code == 0, err
    assert again.splitlines()[1:] == out.splitlines()[1:]  # all but the name line
    back = getattr(getattr(apply_overrides(params, {row.key: value}), row.section), row.name)
    assert back == pytest.approx(value, rel=1e-15) if not row.choices else back == value


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("row", ROWS, **_IDS)
def test_vary(row, joint):
    model, params = build_actuator_model(), preset(joint)
    theta = np.deg2rad(60.0)
    if not row.vary:
        with pytest.raises(ActuatorError, match=row.key.replace(".", r"\.")):
            model.evaluate("k_lim", [theta], params, vary={row.key: [1.0]})
        return
    value = _value(row, params)
    try:
        varied = model.evaluate("k_lim", [theta], params, vary={row.key: [value]})
    except ActuatorError as err:  # a parameter this joint does not use, by name
        assert row.key in str(err), err
        return
    # the same number as the parameter set with the value written in, when that set is valid
    try:
        written = apply_overrides(params, {row.key: value})
    except ActuatorError:
        return
    if theta <= reachable_range(written).theta_max:
        assert varied[0] == pytest.approx(model.evaluate("k_lim", theta, written), rel=1e-12)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A short logged step of each joint (u held between samples), as ``fit`` reads it."""
    from kitune.tuning.simulate import run_scenario
    paths = {}
    for joint in JOINTS:
        params = preset(joint)
        fast = joint.endswith("fig6")  # its damped mode needs samples every 28 ms at most
        run = run_scenario(build_actuator_model(), params, "step", 1e-4 if fast else 0.1,
                           duration=0.5 if fast else 1.0, output_rate=100 if fast else 30).runs[0]
        path = tmp_path_factory.mktemp("logs") / f"{joint}.csv"
        rows = ["t,theta_deg,u"] + [f"{t:.17g},{np.rad2deg(th):.17g},{u:.17g}"
                                    for t, th, u in zip(run.t, run.theta, run.u)]
        path.write_text("\n".join(rows) + "\n")
        paths[joint] = path
    return paths


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("row", ROWS, **_IDS)
def test_fit_free(row, joint, logs):
    code, _, err = _run(["fit", str(logs[joint]), "--preset", joint, "--free", row.key])
    _clear(code, err, row, "fit")
    if not row.fit:
        assert code == 2 and "cannot fit" in err, err


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("row", ROWS, **_IDS)
def test_tune_uncertain(row, joint):
    """The sampled robust tuning over each row's box; the proof over the same box is
    ``certify --uncertain``'s, tested row by row below (``tune`` proves by calling it)."""
    params = preset(joint)
    if row.choices:
        span = f"{row.choices[0]}:{row.choices[-1]}"
    else:
        span = _interval(row, params)
    code, _, err = _run(["tune", "--preset", joint, "--uncertain", f"{row.key}={span}",
                         "--uncertain-samples", "0", "--no-certify"])
    _clear(code, err, row, "tune")
    if not row.uncertain:
        assert code == 2, err


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("row", ROWS, **_IDS)
def test_certify_uncertain(row, joint):
    params = preset(joint)
    span = f"{row.choices[0]}:{row.choices[-1]}" if row.choices else _interval(row, params)
    k_i = "1e-5" if joint.endswith("fig6") else "0.05"
    code, _, err = _run(["certify", "--preset", joint, "--k-i", k_i, "--uncertain",
                         f"{row.key}={span}", "--max-boxes", "20", "--time-limit", "0.5"])
    _clear(code, err, row, "certify")
    if not row.uncertain:
        assert code == 2, err
