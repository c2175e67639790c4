"""The loop as configured, at a set of operating points: one result for every command."""

from dataclasses import dataclass

from ...symbolic.results import Result
from ..analysis import MarginSweep, loop_margins_all, margin_sweep, operating_loop
from ..sampled import SampledLoop, check_sample_time, sampled_margins

__all__ = ["LoopAnalysis", "loop_analysis", "HEADLINE"]

#: The per-point margins every command reports from the one vectorised sweep (the CasADi
#: closed form, or python-control on request): the same numbers from ``margins`` and ``loop``.
HEADLINE = ("gain_margin", "phase_margin_deg", "delay_margin_s", "crossover_rad_s", "stable")


@dataclass(frozen=True)
class LoopAnalysis(Result):
    """The continuous loop (and, with a sampled controller, the sampled one) at each point.

    Attributes
    ----------
    sweep : MarginSweep
        The margins, poles, damping and decay at every point, in one vectorised pass: the
        headline numbers (``HEADLINE``) of every command.
    loops : list of OperatingLoop
        The loop L(s) at each point.
    every : list of LoopMargins
        Every gain and phase crossover of each point's loop, its stability margin sm and Ms
        (allmargin), the headline numbers being ``sweep``'s.
    controller : Controller
        The controller as configured.
    sampled : list of SampledMargins or None
        The sampled loop's margins at each point, with a sampled controller.
    """

    sweep: MarginSweep
    loops: list
    every: list
    controller: object
    sampled: list | None

    def points(self):
        """Per point: the sweep's row, every crossover, sm, Ms, and the sampled margins.

        Returns
        -------
        list of dict
        """
        rows = self.sweep.to_dict()["points"]
        for j, (row, m) in enumerate(zip(rows, self.every)):
            row.update({k: v for k, v in m.to_dict().items() if k not in HEADLINE})
            if self.sampled is not None:
                row["sampled"] = self.sampled[j].to_dict()
        return rows

    def to_dict(self, *, models=False):
        """What ``kitune margins --json`` prints (``models``: and ``kitune loop --json``, each
        point's loop as a transfer function too): the sweep's fields, every point with all its
        crossovers (and the sampled margins), the units, the sampling.

        Parameters
        ----------
        models : bool
            Each point's L(s) as ``num``/``den`` and its coefficients (``OperatingLoop``).

        Returns
        -------
        dict
        """
        data = self.sweep.to_dict()
        points = self.points()
        if models:
            points = [{**op.to_dict(), **p} for op, p in zip(self.loops, points)]
        data["points"] = points
        data["units"].update(gain_crossovers_rad_s="rad/s", phase_crossovers_rad_s="rad/s",
                             stability_margin="-", ms="-")
        if models:
            data["units"].update(num="rad/(s^3) per rad", den="descending powers of s")
        if self.sampled is not None:
            data["sampling"] = self.controller.summary()
        return data


def loop_analysis(model, params, theta, k_i, controller, *, method="closed-form", disk=False,
                  inertia=None, payload_mass=None):
    """The loop as configured at each angle: continuous margins in one vectorised pass, every
    crossover, and the sampled loop's exact margins when the controller is sampled.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The actuator.
    theta : array_like, shape (n,)
        Reference angles [rad].
    k_i : float
        Integral gain [1/(rad s), or bar/(rad s) in co-contraction].
    controller : Controller
        The controller as it runs (``Controller()``: continuous).
    method : str
        ``"closed-form"`` (CasADi) or ``"python-control"`` for the sweep.
    disk : bool
        Add python-control's disk margin.
    inertia : float, optional
        Link inertia instead of ``dynamics.inertia`` [kg m^2].
    payload_mass : float, optional
        Tip payload [kg].

    Returns
    -------
    LoopAnalysis

    Raises
    ------
    PhysicalRangeError
        A sample time longer than 100 times the loops' slowest time constant
        (``check_sample_time``).
    """
    loads = {"inertia": inertia, "payload_mass": payload_mass}
    sweep = margin_sweep(model, params, theta, k_i, method=method, disk=disk, **loads)
    loops = [operating_loop(model, params, th, k_i, **loads) for th in sweep.theta]
    every = [loop_margins_all(op) for op in loops]
    if controller.sampled:
        check_sample_time(controller, loops)
    sampled = ([sampled_margins(SampledLoop.at(op, controller)) for op in loops]
               if controller.sampled else None)
    return LoopAnalysis(sweep, loops, every, controller, sampled)
