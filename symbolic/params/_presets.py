"""Named presets: the paper's joints and the rig, as parameter dicts in the TOML schema."""

import functools
import math

from ..errors import ConfigError, did_you_mean

__all__ = ["PRESETS", "DEFAULT_PRESET", "RIG_MUSCLE", "RIG_REACH_DEG", "preset_descriptions",
           "preset_dict"]

_PAPER = "Bonnaud et al. 2015"
_MASS_NOTE = "link mass 0.5 kg at l_g 0.25 m assumed (the paper gives none)"
_PAYLOAD_NOTE = ("tip loads to 0.8 kg at 0.474 m (+100 % inertia per 0.2 kg, as in the paper); "
                 "tuned for inertias up to 0.225 kg m^2 (+400 %)")


def _paper_dict(b):
    muscle = {"l0": 0.5, "f_max": 1000.0, "eps_max": 0.25}
    return {
        "geometry": {"a": 0.5, "b": b, "r": 0.025},
        "biceps": dict(muscle),
        "triceps": dict(muscle),
        "dynamics": {"inertia": 0.045, "viscous": 100.0, "mass": 0.5, "l_g": 0.25,
                     "gravity": 9.81, "mount_deg": 0.0},
        "payload": {"mass_max": 0.8, "distance": 0.474},
        "tuning": {"theta_min_deg": 20.0, "theta_max_deg": 140.0, "inertia_max": 0.225,
                   "gain_margin": 2.0, "phase_margin_deg": 30.0},
    }


#: The rig's McKibben muscles: 2 cm² section, and a braid and end effect chosen so that one
#: muscle gives F(P_max, 0) = 1000 N and ε_max = 0.25 at P_max = 4 bar (the paper's linear
#: law's numbers): (α - β) π r0² P_max = 1000 N and (1 - sqrt(β/α))/k = 0.25.
RIG_MUSCLE = {"r0": math.sqrt(2e-4 / math.pi), "alpha0_deg": math.degrees(math.acos(math.sqrt(
    (1000.0 / (2e-4 * 4e5) + 1) / (1000.0 / (2e-4 * 4e5) + 3)))), "p_max_bar": 4.0}
RIG_MUSCLE["k_end"] = (1 - math.sqrt(1 / (3 * math.cos(math.radians(RIG_MUSCLE["alpha0_deg"]))**2))
                       ) / 0.25
#: The rig's measured reach [deg], which the attachment offsets reproduce.
RIG_REACH_DEG = 120.0


def _rig_offset(a, b, l0, eps_max, reach_deg):
    """The hooks' offset h = h_a = h_b that puts the biceps' full contraction at
    ``reach_deg``: CasADi's Newton rootfinder on ε_b(reach) - ε_max = 0 in h [m]."""
    import casadi as ca
    h = ca.SX.sym("h")
    th = math.radians(reach_deg)
    length2 = (a**2 + b**2 + 2 * a * b * math.cos(th)
               + 2 * h**2 - 2 * h**2 * math.cos(th) - 2 * (a + b) * h * math.sin(th))
    gap = ((a + b) - ca.sqrt(length2)) / l0 - eps_max   # L(0) = a + b when h_a = h_b
    solve = ca.rootfinder("rig_offset", "newton", ca.Function("gap", [h], [gap]),
                          {"abstol": 1e-14})
    return float(solve(0.01))


def _rig_dict():
    d = _paper_dict(0.07)
    mck = {k: RIG_MUSCLE[k] for k in ("r0", "alpha0_deg", "k_end")}
    d["biceps"] = {"l0": 0.5, "law": "mckibben", **mck, "viscous": 100.0}
    d["triceps"] = {"l0": 0.33, "law": "mckibben", **mck, "count": 2, "viscous": 100.0}
    h = _rig_offset(0.5, 0.07, 0.5, 0.25, RIG_REACH_DEG)
    d["geometry"].update(h_a=h, h_b=h)
    d["dynamics"]["viscous"] = 0.01
    d["pressure"] = {"p_max_bar": RIG_MUSCLE["p_max_bar"]}
    return d


#: Named presets: name -> (one-line description, a function giving the parameter dict in the
#: TOML schema; the rig's solves for its offsets, so it is built when first asked for).
PRESETS = {
    "bonnaud2015-fig4": (
        f"{_PAPER} Fig. 4: identical muscles l0 0.5 m, 1000 N, eps_max 0.25; a 0.5 m, b 0.05 m, "
        f"r 0.025 m; I 0.045 kg m^2, f_v 100 N m s/rad; {_MASS_NOTE}",
        functools.partial(_paper_dict, 0.05)),
    "bonnaud2015-fig6": (
        f"{_PAPER} Fig. 6 (the default): as Fig. 4 but b = 0.14a = 0.07 m; {_MASS_NOTE}; "
        f"{_PAYLOAD_NOTE}",
        functools.partial(_paper_dict, 0.07)),
    "bonnaud2015-rig": (
        f"{_PAPER} test rig, as physical joint: McKibben biceps l0 0.50 m and two lateral "
        f"triceps l0 0.33 m, 2 cm^2 section, braid {RIG_MUSCLE['alpha0_deg']:.1f} deg and end "
        f"effect k {RIG_MUSCLE['k_end']:.3f} chosen for F(P_max, 0) = 1000 N and eps_max 0.25 at "
        f"p_max 4 bar (assumed); equal hook offsets h_a = h_b found by a CasADi rootfinder so "
        f"that the reach is the measured 120 deg; muscle damping c = 100 N s/m per section, a "
        f"reading of the paper's f_v (not a measurement), joint f_v 0.01 N m s/rad assumed; "
        f"geometry and link of Fig. 6; {_MASS_NOTE}",
        functools.cache(_rig_dict)),
}
DEFAULT_PRESET = "bonnaud2015-fig6"


def preset_descriptions():
    """List of ``(name, description)`` for every preset."""
    return [(name, desc) for name, (desc, _) in PRESETS.items()]


def preset_dict(name):
    """A preset's parameter dict in the TOML schema (a fresh copy).

    Parameters
    ----------
    name : str
        One of ``PRESETS``.

    Returns
    -------
    dict

    Raises
    ------
    ConfigError
        An unknown preset, with a did-you-mean hint.
    """
    if not isinstance(name, str) or name not in PRESETS:
        raise ConfigError(f"preset={name!r} is not a known preset{did_you_mean(name, PRESETS)}")
    return {k: dict(v) for k, v in PRESETS[name][1]().items()}


