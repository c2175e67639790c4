"""A gain safe over a box of uncertain parameters as well as over θ and the load.

The box is sampled at its corners, its centre and a Latin-hypercube set of interior points;
at each the gain is tuned over the actuator's domain, and the robust gain is the smallest of
them, verified at every sample. This is sampling, not a proof: a certificate over the
continuous box is the certification issue's (``kitune certify``).
"""

import dataclasses
import itertools
from dataclasses import dataclass, field

import numpy as np

from ...symbolic import InfeasibleError, OptionError, apply_overrides
from ...symbolic.errors import format_value
from ...symbolic.params import parameter, parse_key_range
from ...symbolic.results import GainScale, Result, gain_dict
from ._optimise import choose_integral_gain, verify_gain

__all__ = ["UncertainBox", "RobustTuning", "robust_gain", "parse_uncertain"]


@dataclass(frozen=True)
class UncertainBox(Result):
    """Intervals of uncertain parameters.

    Attributes
    ----------
    ranges : dict of str to tuple of float
        TOML key -> (low, high) [its TOML unit].
    """

    ranges: dict

    def corners(self):
        """Every corner of the box, as {key: value}."""
        keys = list(self.ranges)
        return [dict(zip(keys, c)) for c in itertools.product(*(self.ranges[k] for k in keys))]

    def centre(self):
        """The centre of the box."""
        return {k: (lo + hi) / 2 for k, (lo, hi) in self.ranges.items()}

    def latin(self, n, seed=0):
        """Latin-hypercube points inside the box, the same every run for a seed.

        Parameters
        ----------
        n : int
            How many points.
        seed : int
            The generator's seed.

        Returns
        -------
        list of dict
        """
        rng = np.random.default_rng(seed)
        keys = list(self.ranges)
        cells = np.array([rng.permutation(n) for _ in keys]).T
        u = (cells + rng.uniform(size=cells.shape)) / n
        return [{k: self.ranges[k][0] + u[i, j] * (self.ranges[k][1] - self.ranges[k][0])
                 for j, k in enumerate(keys)} for i in range(n)]


@dataclass(frozen=True)
class RobustTuning(Result):
    """The gain safe at every sample of the box, and where it binds.

    Attributes
    ----------
    k_i : float
        The robust gain [1/(rad s), or bar/(rad s) in co-contraction].
    box : UncertainBox
        The uncertain parameters.
    samples : list of dict
        Per sample: its parameter values, its own tuned gain, whether the robust gain meets
        every requirement there.
    binding : dict
        The sample whose gain is the robust one.
    worst : TuningResult
        The tuning at the binding sample (its domain, margins and verification).
    all_met : bool
        Every sample meets every requirement at ``k_i``.
    gain_scale : GainScale or None
        The gain's unit and pressure scale.
    actuator : dict
        ``identity()`` of the nominal actuator.
    """

    k_i: float
    box: UncertainBox
    samples: list
    binding: dict
    worst: object = field(repr=False)
    all_met: bool = True
    gain_scale: GainScale | None = None
    actuator: dict = field(default_factory=dict)

    def to_dict(self):
        """The gain, the box, the samples and the binding one's tuning."""
        return {"actuator": self.actuator, **gain_dict(self.k_i, self.gain_scale),
                "uncertain": {k: list(v) for k, v in self.box.ranges.items()},
                "n_samples": len(self.samples), "binding": self.binding,
                "all_met": self.all_met, "samples": self.samples,
                "tuning_at_binding": self.worst.to_dict(),
                "method": "box corners, centre and Latin-hypercube samples; the smallest "
                          "tuned gain, verified at every sample (sampling, not a proof)"}


def parse_uncertain(items, params):
    """``["dynamics.viscous=0.4:0.6"]`` -> UncertainBox, checked.

    Parameters
    ----------
    items : sequence of str
        ``KEY=LO:HI`` [TOML units].
    params : ActuatorParams
        The actuator, for the checks.

    Returns
    -------
    UncertainBox
    """
    ranges = {}
    for item in items:
        key, lo, hi = parse_key_range(item, "uncertain", "dynamics.viscous=0.4:0.6")
        row = parameter(key, use="uncertain", option="uncertain")
        if key in ranges:
            raise OptionError(f"uncertain {key} is given twice", arguments=("uncertain",))
        unit = row.unit
        for value in (lo, hi):  # each end must be a valid actuator, with its own message
            try:
                apply_overrides(params, {key: value})
            except Exception as err:
                raise OptionError(f"uncertain {key}={format_value(lo)}:{format_value(hi)} "
                                  f"{unit}: at {format_value(value)}: {err}",
                                  arguments=("uncertain",)) from err
        ranges[key] = (lo, hi)
    return UncertainBox(ranges)


def robust_gain(model, params, box, domain_of, requirements, *, objective="max-gain",
                n_latin=16):
    """The gain safe at every sample of an uncertain parameter box.

    Parameters
    ----------
    model : ActuatorModel
        The CasADi model.
    params : ActuatorParams
        The nominal actuator.
    box : UncertainBox
        The uncertain parameters.
    domain_of : callable
        ``domain_of(params) -> TuningDomain``: the θ × load domain of one sample.
    requirements : Requirements
        What the gain must meet.
    objective : str
        As ``choose_integral_gain``.
    n_latin : int
        Interior samples besides the corners and the centre.

    Returns
    -------
    RobustTuning

    Raises
    ------
    InfeasibleError
        Where some sample has no safe gain (the sample is named).
    """
    points = box.corners() + [box.centre()] + box.latin(n_latin)
    tuned = []
    for values in points:
        sample = apply_overrides(params, values)
        domain = domain_of(sample)
        try:
            res = choose_integral_gain(model, sample, domain, requirements,
                                       objective=objective, verify=False)
        except InfeasibleError as err:
            where = ", ".join(f"{k} = {format_value(v)}" for k, v in values.items())
            raise InfeasibleError(f"at {where}: {err}") from err
        tuned.append((values, sample, domain, res))
    j = int(np.argmin([res.k_i for *_, res in tuned]))
    k_i = tuned[j][3].k_i
    samples, all_met, worst = [], True, None
    for i, (values, sample, domain, res) in enumerate(tuned):
        if i == j:  # the binding sample: verified in full, python-control on its tightest
            check = verify_gain(model, sample, domain, requirements, k_i,
                                extra=[(res.worst_theta, res.worst_y)])
            worst = dataclasses.replace(res, verified=check)
        else:  # closed form on the dense grid
            check = verify_gain(model, sample, domain, requirements, k_i, n_python_control=4)
        all_met &= check.all_met
        samples.append({**values, "k_i": res.k_i, "met_at_robust_gain": check.all_met})
    values = tuned[j][0]
    return RobustTuning(k_i, box, samples, dict(values), worst, bool(all_met),
                        params.pressure.gain_scale, params.identity())
