"""``kitune explore``: the interactive tuner in the browser (``kitune[explore]``). A command
like those of ``reports.commands``, kept here because the explorer runs those commands."""

from ...symbolic import OptionError
from ...symbolic.errors import check_count
from ..options import add_gain, add_sampling

__all__ = ["LOOP", "NAME", "HELP"]

LOOP = None  # a server: the page says which loop it shows
NAME = "explore"
HELP = ("the interactive tuner in the browser: the stability map, margins, Bode, Nyquist, "
        "root locus and step response, live (needs kitune[explore])")


def add_arguments(sub):
    """The start (gain, target, payload, controller) and where to serve."""
    add_gain(sub, what="the gain to start at (default: what kitune tune gives)")
    sub.add_argument("--theta-d-deg", type=float, metavar="DEG",
                     help="the target angle to start at [deg] (default: the middle of the "
                     "tunable range)")
    sub.add_argument("--payload", type=float, metavar="M", help="tip payload [kg]")
    add_sampling(sub)
    sub.add_argument("--port", type=int, default=0,
                     help="the port to serve on (default 0: a free one)")
    sub.add_argument("--host", default="127.0.0.1",
                     help="the address to bind (default 127.0.0.1: this machine only)")
    sub.add_argument("--no-browser", action="store_true",
                     help="do not open a browser; print the address")


def settings_from(args):
    """The explorer's start from the command line (the same options it writes back)."""
    from ._state import Settings
    if args.k_i_bar is not None:
        raise OptionError("--k-i-bar: start the explorer with --k-i (its page shows both "
                          "units)")
    overrides = []
    for item in args.overrides:
        key, sep, value = item.partition("=")
        if not sep:
            raise OptionError(f"--set {item}: write KEY=VALUE")
        overrides.append((key.strip(), value.strip()))
    return Settings(preset=args.preset_name, config=args.config, overrides=tuple(overrides),
                    k_i=args.k_i, theta_d_deg=args.theta_d_deg, payload=args.payload,
                    sample_time=args.sample_time, delay=args.delay, valve_tau=args.valve_tau,
                    integrator=args.integrator)


def run(args, params):
    """Serve the explorer until Ctrl-C."""
    from ._app import require_panel, serve_app
    require_panel()
    check_count("--port", args.port, lo=0, hi=65535)
    settings = settings_from(args)
    try:
        serve_app(settings, port=args.port, host=args.host, show=not args.no_browser)
    except OSError as err:
        raise OptionError(f"--port {args.port} on {args.host}: cannot serve there "
                          f"({err.strerror or err})") from None
    except KeyboardInterrupt:
        pass
    return {"stopped": True, "actuator": params.identity()}, "kitune explore: stopped"
