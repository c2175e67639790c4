"""Writing parameters: the TOML document ``kitune show`` prints, commented from the schema."""

from typing import TYPE_CHECKING

from ._schema import PARAMETERS
from ._sections import Muscle, TuningDefaults

if TYPE_CHECKING:
    from ._actuator import ActuatorParams

__all__ = ["to_toml", "toml_value"]

#: The keys kitune fits to the joint when they are not written (``tuning_domain``): a preset's
#: joint range 20-140 deg on a joint that reaches 120 deg. Written out, they would be used as
#: written and refused; so a default one is written as a comment, and reads back as not given.
_FITTED_UNLESS_WRITTEN = ("theta_min_deg", "theta_max_deg")


def toml_value(value: str | float, key: str = "") -> str:
    """One value as TOML: a quoted string, a whole number for a count, else a float.

    Parameters
    ----------
    value : str or float
        The value [its key's unit].
    key : str
        The key inside its section (``"count"`` is written as a whole number).

    Returns
    -------
    str
    """
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if key == "count":
        return str(int(value))
    return repr(float(value))


def to_toml(params: "ActuatorParams", *, describe: bool = True) -> str:
    """The parameter set as a TOML document that ``load_config`` reads back unchanged, each
    value commented with its unit and description from the schema. What kitune fits to the
    joint when it is not given is written as it resolves: the joint range's ends that are
    kitune's defaults as comments, so that they are fitted to the joint again when read back,
    and ``tuning.inertia_max`` as the value used (a written value is used as written).

    Parameters
    ----------
    params : ActuatorParams
        The parameter set.
    describe : bool
        Comment each value with its description too; ``False``: its unit only, none for a
        choice (a compact listing, as the report prints it).

    Returns
    -------
    str
    """
    d = params.to_dict()
    if "tuning.inertia_max" not in params.explicit:  # the value used, which then reads back
        d["tuning"]["inertia_max"] = params.inertia_max()[0]
    lines = [f"name = {toml_value(d.pop('name'))}"]
    for section, values in d.items():
        if not values:
            continue
        lines += ["", f"[{section}]"]
        width = max(len(k) for k in values)
        for key, value in values.items():
            row = PARAMETERS[f"{section}.{key}"]
            text = f"{key.ljust(width)} = {toml_value(value, key)}"
            if describe:
                comment = ("" if row.choices else f"{row.unit}: ") + row.description
            else:  # the unit; a choice's value says what it is
                comment = "" if row.choices else row.unit
            if (section == "tuning" and key in _FITTED_UNLESS_WRITTEN
                    and f"tuning.{key}" not in params.explicit
                    and value == getattr(TuningDefaults(), key)):
                text = f"# {text}"
                comment += "; fitted to the joint unless written" if describe else ", fitted"
            lines.append(f"{text.ljust(36)}  # {comment}" if comment else text)
        muscle = getattr(params, section)
        if isinstance(muscle, Muscle) and muscle.law == "mckibben":
            f_max = muscle.force_max(params.pressure.p_max_bar)
            lines += [f"# eps_max = {muscle.contraction_max:.6g}  (derived: the force vanishes)",
                      f"# f_max = {f_max:.6g} N  (derived: at p_max_bar, no contraction)"]
    return "\n".join(lines) + "\n"
