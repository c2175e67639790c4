"""Command-line options that several commands share, and their checks."""

import argparse
import pathlib

from ..symbolic import InfeasibleError, OptionError
from ..symbolic.errors import check_range
from ..symbolic.params import check_gain
from ..symbolic.results import format_gain

from .export import DATA_SUFFIXES, FIGURE_SUFFIXES, check_output_path

__all__ = ["float_list", "add_common", "add_requirements", "add_domain", "domain_from",
           "add_load", "add_out", "add_gain",
           "add_angles", "angles_from", "gain_from", "gain_or_tuned", "check_k_i",
           "load_columns", "out_path", "save_path", "requirements_from", "refuse_unused",
           "add_sampling", "controller_from", "typed_keys"]


def float_list(text):
    """``"20,60,100"`` -> [20.0, 60.0, 100.0], for ``type=`` of an option.

    Parameters
    ----------
    text : str
        Comma-separated numbers [the option's unit].

    Returns
    -------
    list of float
    """
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers, e.g. 20,60,100") from None


def add_common(sub):
    """``--preset``, ``--config``, ``--set`` and ``--json``, on every command.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    """
    sub.add_argument("--preset", dest="preset_name", metavar="NAME",
                     help="start from a named preset (default bonnaud2015-fig6; see 'kitune "
                     "presets')")
    sub.add_argument("--config", metavar="FILE", help="TOML parameter file (see 'kitune show')")
    sub.add_argument("--set", dest="overrides", action="append", default=[],
                     metavar="SECTION.KEY=VALUE",
                     help="override one parameter, e.g. --set dynamics.viscous=0.5 (repeatable)")
    sub.add_argument("--json", action="store_true", help="print one JSON object on stdout")


_REQUIREMENTS = [("--gain-margin", "G", "gain margin, ratio", "gain_margin"),
                 ("--phase-margin-deg", "P", "phase margin [deg]", "phase_margin_deg"),
                 ("--damping-min", "Z", "damping ratio [-]", "damping_min"),
                 ("--decay-rate-min", "A", "decay rate [1/s]", "decay_rate_min")]


def add_requirements(sub, extended):
    """``--gain-margin`` and ``--phase-margin-deg``; with ``extended`` also damping and decay.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    extended : bool
        Add ``--damping-min`` and ``--decay-rate-min``.
    """
    for flag, metavar, what, key in _REQUIREMENTS[:4 if extended else 2]:
        sub.add_argument(flag, type=float, metavar=metavar,
                         help=f"required {what} (default tuning.{key})")


def requirements_from(args, params):
    """The ``Requirements`` of ``params.tuning`` with the options given replaced.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (those of ``add_requirements``, where present).
    params : ActuatorParams
        The actuator.

    Returns
    -------
    Requirements
    """
    from ..tuning.design import Requirements
    return Requirements.from_params(params, **{key: getattr(args, key, None)
                                               for *_, key in _REQUIREMENTS})


def add_domain(sub, what):
    """``--theta-range-deg`` and ``--inertia-max`` or ``--payload-max``: the required range and
    load of a command that designs or sweeps joints.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    what : str
        What the command does over the domain, for the help.
    """
    sub.add_argument("--theta-range-deg", type=float, nargs=2, metavar=("LO", "HI"),
                     help=f"the required range [deg] (default tuning.theta_min_deg, "
                     f"tuning.theta_max_deg): {what}")
    load = sub.add_mutually_exclusive_group()
    load.add_argument("--inertia-max", type=float, metavar="I",
                      help="largest inertia [kg m^2] (default tuning.inertia_max)")
    load.add_argument("--payload-max", type=float, metavar="M",
                      help="over tip payloads 0..M kg at payload.distance instead")


def domain_from(args, params):
    """The ``TuningDomain`` of ``add_domain``'s options.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.
    params : ActuatorParams
        The actuator.

    Returns
    -------
    TuningDomain
    """
    from ..tuning.design import tuning_domain
    return tuning_domain(params, theta_range_deg=args.theta_range_deg,
                         inertia_max=args.inertia_max, payload_max=args.payload_max)


def add_load(sub, payload=True):
    """``--inertia`` (and ``--payload``): one load for the whole command.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    payload : bool
        Add ``--payload`` too.
    """
    sub.add_argument("--inertia", type=float, metavar="I",
                     help="link inertia instead of dynamics.inertia [kg m^2]")
    if payload:
        sub.add_argument("--payload", type=float, metavar="M",
                         help="tip payload at payload.distance [kg]")


def load_columns(args):
    """``inertia=`` and ``payload_mass=`` keywords from ``--inertia`` and ``--payload``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.

    Returns
    -------
    dict
    """
    return {"inertia": getattr(args, "inertia", None),
            "payload_mass": getattr(args, "payload", None)}


def add_out(sub):
    """``--out FILE``: a figure or the data, by suffix.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    """
    sub.add_argument("--out", metavar="FILE",
                     help="write a figure (.png .pdf .svg) or the data (.csv .json)")


def out_path(args):
    """The checked ``--out`` path, or None when not given.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.

    Returns
    -------
    pathlib.Path or None
    """
    if args.out is None:
        return None
    return check_output_path(args.out, FIGURE_SUFFIXES + DATA_SUFFIXES)


def save_path(args):
    """The checked ``--save`` path of a config (never over an existing file, nor the
    ``--config`` read), or None when not given.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.

    Returns
    -------
    pathlib.Path or None
    """
    if args.save is None:
        return None
    path = check_output_path(args.save, (".toml",), option="--save", replace=False)
    if args.config is not None and path.resolve() == pathlib.Path(args.config).resolve():
        raise OptionError(f"--save {args.save} is the --config file itself")
    return path


def refuse_unused(args, used_by, choice, option):
    """Refuse options that the chosen variant of a command would silently ignore.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.
    used_by : dict of str to tuple of str
        Option (as typed) -> the values of ``choice`` that use it.
    choice : str
        The variant chosen, e.g. the map's kind.
    option : str
        The option that chooses it, e.g. ``"--kind"``, for the message.
    """
    for flag, users in used_by.items():
        given = getattr(args, flag.lstrip("-").replace("-", "_"))
        if given is not None and given is not False and choice not in users:
            raise OptionError(f"{flag} is not used by {option} {choice} (only by "
                              f"{', '.join(f'{option} {u}' for u in users)}); leave it out")


def add_angles(sub, *, tunable):
    """``--theta-deg LIST``, defaulting to the actuator's own angles.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    tunable : bool
        Default to the range where a gain can be tuned, not the whole reach.
    """
    where = "the range where a gain can be tuned" if tunable else "the reachable range"
    sub.add_argument("--theta-deg", type=float_list, metavar="LIST",
                     help=f"joint angles [deg], comma-separated (default: the multiples of 20 "
                     f"inside {where})")


def angles_from(args, params, *, tunable):
    """``--theta-deg`` checked against the reach, or the default angles [rad].

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (``--theta-deg``, and ``--payload`` where the command has it).
    params : ActuatorParams
        The actuator.
    tunable : bool
        As for ``add_angles``.

    Returns
    -------
    ndarray
        The angles [rad].
    """
    from ..symbolic.statics import check_theta, default_angles
    angles = args.theta_deg
    if angles is None:
        angles = default_angles(params, tunable=tunable,
                                payload_mass=getattr(args, "payload", None) or 0.0)
    return check_theta("--theta-deg", angles, params)


def add_gain(sub, *, required=False, what="integral gain"):
    """``--k-i`` (for the normalised control) or ``--k-i-bar`` (the number dialled into a
    pressure controller), one of them.

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    required : bool
        One of the two must be given.
    what : str
        What the gain is for, in the help.
    """
    group = sub.add_mutually_exclusive_group(required=required)
    group.add_argument("--k-i", type=float, metavar="K",
                       help=f"{what} [1/(rad s); bar/(rad s) when pressure.mode is "
                       f"co-contraction]")
    group.add_argument("--k-i-bar", type=float, metavar="K",
                       help=f"{what} in bar/(rad s), as a pressure controller takes it (needs "
                       f"pressure.p_max_bar)")


def gain_from(args, params):
    """The gain from ``--k-i`` or ``--k-i-bar``, checked, in the unit of the actuator's
    control (``params.pressure.gain_scale.unit``); None when neither was given.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (those of ``add_gain``).
    params : ActuatorParams
        The actuator, for its pressure scale.

    Returns
    -------
    float or None
        [1/(rad s), or bar/(rad s) for a control in bar].
    """
    if args.k_i_bar is None:
        return None if args.k_i is None else check_k_i(args.k_i)
    scale = params.pressure.gain_scale
    if scale.bar is None:
        raise OptionError("--k-i-bar needs a pressure scale: set pressure.p_max_bar (bar), or "
                          "give --k-i in 1/(rad s)")
    check_range("--k-i-bar", args.k_i_bar, 0.0, None, "bar/(rad s)", lo_open=True)
    if scale.unit == "bar/(rad s)":
        return check_gain("--k-i-bar", args.k_i_bar)
    return check_gain(f"--k-i-bar={args.k_i_bar:g} bar/(rad s) / pressure.p_max_bar",
                      args.k_i_bar / scale.bar)


def gain_or_tuned(args, model, params, what, controller=None, prove=True):
    """``--k-i`` (or ``--k-i-bar``), or else the gain ``kitune tune`` recommends for the loop
    as configured, with a note.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (those of ``add_gain``).
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    what : str
        What the command does with the gain, for the message when there is none.
    controller : Controller, optional
        The controller as it runs (default the continuous one): a sampled one's gain is the
        sampled loop's.
    prove : bool
        Prove it as ``kitune tune`` does (when python-flint is installed); False takes the
        continuous loop's gain ``PROOF_STEP`` below the sampled optimum without the
        certificate, the gain tune proves when its first certificate succeeds (a command
        that only runs the gain, fast).

    Returns
    -------
    k_i : float
        [1/(rad s), or bar/(rad s) in co-contraction].
    notes : list of str
        Where the gain came from, when it was tuned.
    """
    k_i = gain_from(args, params)
    if k_i is not None:
        return k_i, []
    from ..tuning.certify import PROOF_STEP
    from ..tuning.design import Requirements, tune_loop, tuning_domain
    try:
        res = tune_loop(model, params, tuning_domain, Requirements.from_params(params),
                        controller=controller, verify=False, certify=None if prove else False)
    except InfeasibleError as err:
        raise InfeasibleError(f"no --k-i given, and kitune tune finds no gain: {err}; "
                              f"give --k-i to {what} anyway") from err
    if res.sampled is not None:
        k_i, how = res.k_i, "the sampled loop's"
    elif prove:
        k_i, how = res.k_i, ("proven" if res.proven else "verified on samples, not proven")
    else:
        k_i = res.continuous.k_i * (1 - PROOF_STEP)
        how = (f"{100 * PROOF_STEP:g} % below its sampled optimum, where kitune tune proves "
               f"it")
    return k_i, [f"{format_gain(k_i, params.pressure.gain_scale, 6)} from kitune tune "
                 f"({how}; max-gain, defaults of [tuning]); give --k-i to choose another"]


def check_k_i(value, option="--k-i"):
    """A gain from the command line: finite and positive.

    Parameters
    ----------
    value : float
        The gain [1/(rad s)].
    option : str
        The option's name, for the message.

    Returns
    -------
    float
    """
    if value is None:
        raise OptionError(f"{option} is required: the integral gain [1/(rad s)]")
    return check_gain(option, value)


#: The sampling options and the ``[controller]`` keys they override.
_SAMPLING = (("--sample-time", "sample_time"), ("--delay", "delay"),
             ("--valve-tau", "valve_tau"), ("--integrator", "integrator"))


def add_sampling(sub):
    """``--sample-time``, ``--delay``, ``--valve-tau`` and ``--integrator`` (default: the
    ``[controller]`` section).

    Parameters
    ----------
    sub : argparse.ArgumentParser
        The command's parser.
    """
    from ..symbolic.params import INTEGRATORS
    sub.add_argument("--sample-time", type=float, metavar="TS",
                     help="the controller's period [s] (default controller.sample_time): the "
                     "sampled loop (zero-order hold, exact) beside the continuous one")
    sub.add_argument("--delay", type=float, metavar="TD",
                     help="transport delay in the control path [s], any fraction of Ts "
                     "(default controller.delay, else 0)")
    sub.add_argument("--valve-tau", type=float, metavar="T",
                     help="time constant of the pressure valve's first-order lag [s] (default "
                     "controller.valve_tau, else 0)")
    sub.add_argument("--integrator", choices=INTEGRATORS,
                     help="how the rig integrates: u[n+1] = u[n] + Ts k_I e[n] (euler, the "
                     "default) or tustin (default controller.integrator)")


def controller_from(args, params):
    """The controller as it runs: ``[controller]`` with the sampling options over it.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (those of ``add_sampling``).
    params : ActuatorParams
        The actuator, whose ``controller`` section gives the defaults.

    Returns
    -------
    Controller
        ``sampled`` is False for the continuous controller.
    """
    import dataclasses
    given = {key: getattr(args, option[2:].replace("-", "_")) for option, key in _SAMPLING}
    given = {k: v for k, v in given.items() if v is not None}
    for option, key in _SAMPLING[:3]:
        if key in given:
            check_range(option, given[key], 0.0, None, "s", lo_open=key == "sample_time")
    if given.get("sample_time", params.controller.sample_time) is None:
        extra = [option for option, key in _SAMPLING[1:] if given.get(key)]
        if extra:
            raise OptionError(f"{extra[0]} acts on the sampled loop: give --sample-time TS too "
                              f"(or controller.sample_time in the config)")
    controller = dataclasses.replace(params.controller, **given) if given else params.controller
    if controller.sampled and controller.delay:
        from ..tuning.sampled import MAX_DELAY_STEPS
        name = "--delay" if "delay" in given else "controller.delay"
        check_range(name, controller.delay, 0.0, MAX_DELAY_STEPS * controller.sample_time, "s",
                    what=f"{MAX_DELAY_STEPS} sample times (the delay line is part of the "
                    f"loop's state)")
    return controller


def typed_keys(args):
    """The parameters the sampling options set, as the user typed them:
    ``{"controller.sample_time": "--sample-time"}`` when ``--sample-time`` was given.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options.

    Returns
    -------
    dict of str to str
    """
    return {f"controller.{key}": option for option, key in _SAMPLING
            if getattr(args, key, None) is not None}
