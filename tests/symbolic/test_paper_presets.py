"""The paper's presets reproduce the paper's model bit for bit, whatever the model gains.

``tests/data/paper_presets.npz`` holds every quantity of ``bonnaud2015-fig4`` and ``-fig6`` on a
200-angle grid, written by kitune at commit 65b2c07 (before attachment offsets, muscle counts
and muscle damping existed). Regenerate it, only after a deliberate change of the paper's
model, with ``KITUNE_REGENERATE_GOLDEN=1 pytest tests/symbolic/test_paper_presets.py``.
"""

import os
import pathlib

import numpy as np
import pytest

from kitune.symbolic import preset

DATA = pathlib.Path(__file__).resolve().parents[1] / "data" / "paper_presets.npz"
NAMES = ["length_ab", "shortening", "moment_arm", "eps_biceps", "eps_triceps", "force_biceps",
         "force_triceps", "f", "g", "df", "dg", "torque", "stiffness", "u_eq", "tau_gravity",
         "stiffness_eff", "u_eq_gravity", "inertia_total", "a2", "a1", "a0", "b0", "k_lim",
         "k_lim_gravity", "gain_margin", "phase_margin_deg", "crossover", "delay_margin",
         "damping_min", "decay_rate", "k_max", "k_min", "k_gain", "k_phase", "jacobian"]


def _values(model, name, theta):
    return model.evaluate(NAMES, theta, preset(name), u=0.7, k_i=3e-4,
                          requirements=(2.0, 30.0, 0.0, 0.0))


@pytest.mark.parametrize("name", ["bonnaud2015-fig4", "bonnaud2015-fig6"])
def test_paper_presets_are_unchanged_bit_for_bit(model, name):
    golden = np.load(DATA)
    theta = golden[f"{name}/theta"]
    values = _values(model, name, theta)
    if os.environ.get("KITUNE_REGENERATE_GOLDEN"):
        data = dict(golden)
        data.update({f"{name}/{k}": np.asarray(values[k], dtype=float) for k in NAMES})
        np.savez_compressed(DATA, **data)
        pytest.skip("regenerated the golden file")
    changed = [k for k in NAMES if not np.array_equal(np.asarray(values[k], dtype=float),
                                                      golden[f"{name}/{k}"])]
    assert not changed, f"{name}: not bit for bit: {changed}"
