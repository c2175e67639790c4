"""The explorer's state and its views, without a browser: what the page shows, computed.

The page's controls are a command line. Every change is written as the ``kitune`` arguments it
stands for (``--preset``/``--config``, ``--set KEY=VALUE``, ``--k-i``, ``--theta-deg``, the
load, the sampling options), parsed by kitune's own parser and resolved by the functions the
commands use, so a bad value gets the message the command line gives, "copy command" is the
command that reproduces the view, and "tune", "save config" and "export report" run the
commands themselves.
"""

import math
import shlex
import subprocess
import sys
from dataclasses import dataclass, field, replace

import numpy as np

from ...symbolic import ActuatorError, OptionError, resolve_params
from ...symbolic.errors import format_value
from ...symbolic.results import Result

__all__ = ["Settings", "Explorer", "MAP_GAINS", "THETA_POINTS"]

#: Points across θ of the margins' views and the map's columns.
THETA_POINTS = 121
#: Rows of the map: gains from the tuned gain / 100 to × 100, logarithmic.
MAP_GAINS = 81
#: Gains of the root locus, from k_I / 1000 to × 1000, logarithmic.
_LOCUS_GAINS = 241
#: Frequencies of the Bode and Nyquist views [decades around the crossover].
_DECADES = 3.0
_FREQUENCIES = 400


@dataclass(frozen=True)
class Settings(Result):
    """What the page's controls hold, as ``kitune`` takes it on the command line.

    Attributes
    ----------
    preset : str or None
        ``--preset``.
    config : str or None
        ``--config`` (a TOML file).
    overrides : tuple of (str, str)
        ``--set KEY=VALUE``, in order.
    k_i : float or None
        ``--k-i`` [1/(rad s), or bar/(rad s) in co-contraction]; None: the tuned gain.
    theta_d_deg : float or None
        ``--theta-deg``, the target angle [deg]; None: the middle of the tunable range.
    payload : float or None
        ``--payload`` [kg].
    sample_time, delay, valve_tau : float or None
        ``--sample-time``, ``--delay``, ``--valve-tau`` [s].
    integrator : str or None
        ``--integrator``.
    """

    preset: str | None = None
    config: str | None = None
    overrides: tuple = ()
    k_i: float | None = None
    theta_d_deg: float | None = None
    payload: float | None = None
    sample_time: float | None = None
    delay: float | None = None
    valve_tau: float | None = None
    integrator: str | None = None

    def common(self):
        """The arguments every command takes: the actuator and the sampling options."""
        argv = []
        if self.preset is not None:
            argv += ["--preset", self.preset]
        if self.config is not None:
            argv += ["--config", self.config]
        for key, value in self.overrides:
            argv += ["--set", f"{key}={value}"]
        for option, value in (("--sample-time", self.sample_time), ("--delay", self.delay),
                              ("--valve-tau", self.valve_tau)):
            if value is not None:
                argv += [option, _number(value)]
        if self.integrator is not None:
            argv += ["--integrator", self.integrator]
        return argv

    def argv(self, command):
        """The command line of a command for these settings.

        Parameters
        ----------
        command : str
            ``margins``, ``simulate``, ``tune``, ``report`` or ``show``.

        Returns
        -------
        list of str
        """
        argv = [command] + self.common()
        if command in ("margins", "simulate") and self.k_i is not None:
            argv += ["--k-i", _number(self.k_i)]
        if command == "margins" and self.theta_d_deg is not None:
            argv += ["--theta-deg", _number(self.theta_d_deg)]
        if command == "margins" and self.payload is not None:
            argv += ["--payload", _number(self.payload)]
        if command == "simulate":  # the step to θ_d, under the payload when there is one
            argv += ["--scenario", "step" if self.payload is None else "payload"]
            if self.payload is not None:
                argv += ["--payloads", _number(self.payload)]
            if self.theta_d_deg is not None:
                argv += ["--target-deg", _number(self.theta_d_deg)]
        return argv

    def with_override(self, key, value):
        """These settings with ``--set key=value`` (replacing an earlier one of that key).

        Parameters
        ----------
        key : str
            A TOML key.
        value : str or float
            Its value [its TOML unit].

        Returns
        -------
        Settings
        """
        rest = tuple((k, v) for k, v in self.overrides if k != key)
        return replace(self, overrides=rest + ((key, str(value)),))


def _number(value):
    """A float as the command line takes it back exactly (repr's shortest round trip)."""
    return repr(float(value))


#: ``kitune tune``'s answers by joint and controller: every page of a server starts from one.
_TUNED: dict = {}


def parse(argv):
    """kitune's own parser on ``argv``; a usage error as an OptionError with its message."""
    import contextlib
    import io

    from ..commands import COMMANDS
    from ..export import version
    from ..parsing import build_parser
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return build_parser(COMMANDS, version()).parse_args(argv)
    except SystemExit:
        raise OptionError(err.getvalue().splitlines()[0].split("error: ", 1)[-1]) from None


def message(err, args):
    """An error as the command line says it (``kitune margins: error: ...`` without the
    prefix): the options named as typed."""
    from ..parsing import as_typed
    return as_typed(err, args) if args is not None else str(err)


@dataclass
class Resolved:
    """The loop the settings describe: the actuator, gain, target and controller."""

    args: object
    params: object
    k_i: float
    theta_d: float
    controller: object
    loads: dict = field(default_factory=dict)


class Explorer:
    """The explorer's state: settings that resolved, and the views computed from them.

    Parameters
    ----------
    settings : Settings
        Where to start; the gain defaults to the tuned one, the target to the middle of the
        tunable range.

    Raises
    ------
    ActuatorError
        Settings that do not resolve (the command line's message).
    """

    def __init__(self, settings=Settings()):
        from ...symbolic.model import build_actuator_model
        self.model = build_actuator_model()
        self._maps, self._grid = {}, (None, None)
        self.tuned = None
        resolved = self._resolve(settings)
        if settings.k_i is None or settings.theta_d_deg is None:
            tuned = self.tune_gain(settings) if settings.k_i is None else settings.k_i
            target = settings.theta_d_deg
            if target is None:
                from ...symbolic.statics import tunable_range
                tr = tunable_range(resolved.params)
                target = round((tr.theta_lo_deg + tr.theta_hi_deg) / 2, 1)
            settings = replace(settings, k_i=tuned, theta_d_deg=target)
            resolved = self._resolve(settings)
        self.settings, self.resolved = settings, resolved

    # -- settings -----------------------------------------------------------------------
    def _resolve(self, settings):
        """The settings through the command line's own functions (``kitune margins``)."""
        from ..options import angles_from, controller_from, gain_from, load_columns
        args = parse(settings.argv("margins") if settings.k_i is not None
                     else settings.argv("tune"))
        try:
            params = resolve_params(args.preset_name, args.config, args.overrides)
            controller = controller_from(args, params)
            if settings.k_i is None:
                return Resolved(args, params, math.nan, math.nan, controller)
            k_i = gain_from(args, params)
            theta = (float(angles_from(args, params, tunable=True)[0])
                     if settings.theta_d_deg is not None else math.nan)
            loads = load_columns(args)
        except ActuatorError as err:
            raise type(err)(message(err, args)) from None
        return Resolved(args, params, k_i, theta, controller, loads)

    def update(self, **changes):
        """Apply control changes; the new state, or the command line's message and the last
        good state kept.

        Parameters
        ----------
        **changes
            Fields of ``Settings``; ``set=(key, value)`` for a parameter.

        Returns
        -------
        str or None
            The error message, or None when the change was applied.
        """
        settings = self.settings
        if "set" in changes:
            settings = settings.with_override(*changes.pop("set"))
        settings = replace(settings, **changes)
        try:
            resolved = self._resolve(settings)
            self._check_loop(resolved)
        except ActuatorError as err:
            return str(err)
        if resolved.params.digest != self.resolved.params.digest:
            self.tuned = None  # a new joint: its tuned gain again, on demand
        self.settings, self.resolved = settings, resolved
        return None

    def _check_loop(self, r):
        """What ``kitune margins`` refuses beyond the options, with its messages: a payload
        out of range (the loop at θ_d checks the loads), a sample time too long."""
        from ...tuning.analysis import operating_loop
        from ...tuning.sampled import check_sample_time
        if r.controller.sampled or any(v is not None for v in r.loads.values()):
            try:
                op = operating_loop(self.model, r.params, r.theta_d, r.k_i, **r.loads)
                if r.controller.sampled:
                    check_sample_time(r.controller, [op])
            except ActuatorError as err:
                raise type(err)(message(err, r.args)) from None

    # -- the commands -------------------------------------------------------------------
    def run(self, command, *extra):
        """Run a kitune command on the current settings: (data, text) as it prints them.

        Parameters
        ----------
        command : str
            Its name.
        *extra : str
            More arguments (``--out FILE``).

        Returns
        -------
        dict, str

        Raises
        ------
        ActuatorError
            With the command line's message.
        """
        args = parse(self.settings.argv(command) + list(extra))
        try:
            params = resolve_params(args.preset_name, args.config, args.overrides)
            return args.run(args, params)
        except ActuatorError as err:
            raise type(err)(message(err, args)) from None

    def tune_gain(self, settings=None):
        """``kitune tune``'s gain for the loop as configured.

        Parameters
        ----------
        settings : Settings, optional
            Other settings than the current ones.

        Returns
        -------
        float
            [1/(rad s), or bar/(rad s) in co-contraction]
        """
        prev = getattr(self, "settings", None)
        self.settings = settings or self.settings
        try:
            r = self._resolve(replace(self.settings, k_i=None))
            key = (r.params.digest, repr(r.controller))  # what kitune tune's answer depends on
            if key not in _TUNED:
                _TUNED[key] = self.run("tune")[0]
            data = _TUNED[key]
        finally:
            if prev is not None:
                self.settings = prev
        self.tuned = (float(data["k_i"]), data.get("binding"), data)
        return self.tuned[0]

    def tune(self):
        """Move the gain to ``kitune tune``'s; the text of what binds.

        Returns
        -------
        str
        """
        k = self.tune_gain()
        self.update(k_i=k)
        return self.binding_text()

    def binding_text(self):
        """What binds the tuned gain, in a line (empty before a tuning)."""
        if self.tuned is None:
            return ""
        k, binding, data = self.tuned
        cont = data.get("continuous", data)
        where = cont.get("worst_theta_deg")
        text = f"tuned k_I = {format_value(k)} {self.gain_unit}"
        if binding:
            text += f", binding: {binding.replace('_', ' ')}"
        if where is not None:
            text += f" at theta = {where:.4g} deg"
        return text

    def save_config(self, path):
        """Write the current actuator and controller as a TOML config that ``--config`` reads
        back; never over an existing file.

        Parameters
        ----------
        path : str
            A ``.toml`` file that does not exist.

        Returns
        -------
        pathlib.Path

        Raises
        ------
        OptionError
            The path exists, is not ``.toml``, or cannot be written.
        """
        import pathlib

        from ...symbolic import apply_overrides, to_toml
        from ..export import check_output_path, write_atomic
        out = check_output_path(path, (".toml",), option="save config", replace=False)
        c = self.resolved.controller  # the sampling options as the config's [controller]
        params = apply_overrides(self.resolved.params, {
            f"controller.{k}": getattr(c, k) for k in ("sample_time", "delay", "valve_tau",
                                                       "integrator")
            if getattr(c, k) is not None})
        text = to_toml(params)
        write_atomic(out, lambda tmp: pathlib.Path(tmp).write_text(text, encoding="utf-8"))
        return out

    def export_report(self, path):
        """``kitune report --output path`` for the current parameters, run as a command of its
        own: in a fresh process the report computes on both cores where the machine has them
        (a process serving pages runs threads, and a report inside it stays on one), and the
        server is not slowed while it runs.

        Parameters
        ----------
        path : str
            A ``.pdf`` file.

        Returns
        -------
        str
            The file written.

        Raises
        ------
        ActuatorError
            With the command line's message (nothing is written).
        """
        argv = self.settings.argv("report") + ["--output", str(path), "--quiet"]
        res = subprocess.run([sys.executable, "-m", "kitune", *argv], capture_output=True,
                             text=True, check=False)
        if res.returncode != 0:
            lines = res.stderr.strip().splitlines() or [f"exit status {res.returncode}"]
            raise ActuatorError(lines[-1].removeprefix("kitune report: error: "))
        return res.stdout.strip()

    def command_lines(self):
        """The ``kitune`` commands that reproduce the view: the margins at θ_d and the step.

        Returns
        -------
        list of str
        """
        return ["kitune " + shlex.join(self.settings.argv(c)) for c in ("margins", "simulate")]

    # -- the views ----------------------------------------------------------------------
    @property
    def gain_unit(self):
        """The gain's unit: 1/(rad s), or bar/(rad s) in co-contraction."""
        return self.resolved.params.pressure.gain_scale.unit

    def gain_labels(self, k_i=None):
        """The gain in words, in both units where the actuator has a pressure scale.

        Parameters
        ----------
        k_i : float, optional
            A gain other than the current one [1/(rad s)].

        Returns
        -------
        str
        """
        from ...symbolic.results import format_gain
        k = self.resolved.k_i if k_i is None else k_i
        return format_gain(k, self.resolved.params.pressure.gain_scale, 6)

    def margins_requirements(self):
        """The ``[tuning]`` requirements (GM, PM, damping, decay) as ``kitune tune`` uses them.

        Returns
        -------
        dict
        """
        from ...tuning.design import Requirements
        return Requirements.from_params(self.resolved.params).to_dict()

    def theta_grid(self):
        """The views' angles: the tunable range of the joint under its payload, cached [rad]."""
        from ...symbolic.statics import tunable_range
        payload = self.resolved.loads.get("payload_mass") or 0.0
        key = (self.resolved.params.digest, payload)
        if self._grid[0] != key:
            tr = tunable_range(self.resolved.params, payload_mass=payload)
            lo, hi = max(tr.theta_lo_deg, 0.5), tr.theta_hi_deg - 0.5
            self._grid = (key, np.deg2rad(np.linspace(lo, hi, THETA_POINTS)))
        return self._grid[1]

    def margins(self):
        """The margins across θ at the current gain (the closed form of ``kitune margins
        --method closed-form``), the requirements, and the numbers at θ_d.

        Returns
        -------
        dict
            ``theta_deg``, ``gain_margin``, ``phase_margin_deg``, ``damping_min``,
            ``stable`` (arrays); ``requirements``; ``at``: the loop at θ_d as ``kitune
            margins --json`` gives its point (and ``sampled`` with a sampled controller).
        """
        from ...tuning.analysis import margin_sweep
        from ...tuning.loop import loop_analysis
        r = self.resolved
        sweep = margin_sweep(self.model, r.params, self.theta_grid(), r.k_i,
                             method="closed-form", **r.loads)
        at = loop_analysis(self.model, r.params, np.array([r.theta_d]), r.k_i, r.controller,
                           method="closed-form", **r.loads)
        return {"theta_deg": np.rad2deg(sweep.theta), "gain_margin": sweep.gain_margin,
                "phase_margin_deg": sweep.phase_margin_deg, "damping_min": sweep.damping_min,
                "stable": sweep.stable, "requirements": self.margins_requirements(),
                "at": at.points()[0], "loop": at.loops[0], "analysis": at}

    def loop_views(self, at=None):
        """Bode, Nyquist and root locus at θ_d: the continuous loop, and the sampled one with a
        sampled controller.

        Parameters
        ----------
        at : dict, optional
            ``margins()``, when computed already.

        Returns
        -------
        dict
        """
        from ...tuning.sampled import SampledLoop
        r = self.resolved
        op = at["loop"] if at is not None else self.margins()["loop"]
        a2, a1, b0, k = op.a2, op.a1, op.b0, r.k_i
        w_c = max(at["at"]["crossover_rad_s"] if at is not None and
                  math.isfinite(at["at"]["crossover_rad_s"]) else math.sqrt(abs(a1)) or 1.0,
                  1e-6)
        omega = np.logspace(math.log10(w_c) - _DECADES, math.log10(w_c) + _DECADES,
                            _FREQUENCIES)
        s = 1j * omega
        L = k * b0 / (s**3 + a2 * s**2 + a1 * s)
        out = {"omega": omega, "L": L, "sampled_L": None}
        gains = k * np.logspace(-3, 3, _LOCUS_GAINS)
        comp = np.zeros((gains.size, 3, 3))
        comp[:, 0, :] = [-a2, -a1, 0.0]
        comp[:, 0, 2] = -gains * b0
        comp[:, 1, 0] = comp[:, 2, 1] = 1.0
        out["locus_gains"] = gains
        out["locus"] = np.linalg.eigvals(comp)
        out["poles"] = np.roots([1.0, a2, a1, k * b0])
        out["plane"] = "s"
        if r.controller.sampled:
            loop = SampledLoop.at(op, r.controller)
            nyq = math.pi / r.controller.sample_time
            wz = omega[omega < nyq]
            out["sampled_L"] = (wz, loop.frequency_response(wz))
            out["plane"] = "z"
            out["locus"] = np.array([np.linalg.eigvals(loop.closed_loop_matrix(g))
                                     for g in gains[::4]])
            out["locus_gains"] = gains[::4]
            out["poles"] = np.linalg.eigvals(loop.closed_loop_matrix())
        return out

    def stability_map(self):
        """The θ × k_I map of the current joint and load: stability and the requirements
        (cached per joint, controller and load).

        Returns
        -------
        StabilityMap
        """
        from ...tuning.maps import theta_k_map
        r = self.resolved
        key = (r.params.digest, repr(r.controller), tuple(sorted(r.loads.items())))
        if key not in self._maps:
            centre = self.tuned[0] if self.tuned is not None else r.k_i
            gains = centre * np.logspace(-2, 2, MAP_GAINS)
            self._maps = {key: theta_k_map(self.model, r.params, self.theta_grid(), gains,
                                           controller=r.controller, **r.loads)}
        return self._maps[key]

    def step(self):
        """The nonlinear step to θ_d at the current gain, as ``kitune simulate --scenario
        step`` runs it (``--scenario payload`` under a payload; continuous or sampled, from
        its default start).

        Returns
        -------
        ScenarioResult
        """
        from ...tuning.simulate import run_scenario
        r, payload = self.resolved, self.resolved.loads.get("payload_mass")
        if payload is None:
            return run_scenario(self.model, r.params, "step", r.k_i,
                                target_deg=math.degrees(r.theta_d), output_points=1500)
        return run_scenario(self.model, r.params, "payload", r.k_i, payloads=(payload,),
                            payload_target_deg=math.degrees(r.theta_d), output_points=1500)
