"""``kitune explore``: the interactive tuner in the browser (Panel on Bokeh, ``kitune[explore]``).

The state and its views (``Explorer``) need only kitune; the page (``explore``, ``serve``)
needs Panel.
"""

from ._app import serve_app as serve
from ._state import Explorer, Settings

__all__ = ["Explorer", "Settings", "explore", "serve"]


def explore(params=None, **settings):
    """The explorer as a Panel layout, for a notebook or a server.

    Parameters
    ----------
    params : ActuatorParams or str, optional
        The actuator (a parameter set, or a preset's name); default the default preset.
    **settings
        Fields of ``Settings`` (``k_i``, ``theta_d_deg``, ``sample_time``, ...).

    Returns
    -------
    panel.viewable.Viewable
    """
    from ._app import build_app
    return build_app(_explorer(params, settings))


def _explorer(params, settings):
    """An Explorer for a parameter set (written to a temporary config) or a preset's name."""
    if params is None or isinstance(params, str):
        return Explorer(Settings(preset=params, **settings))
    import tempfile

    from ...symbolic import to_toml
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False,
                                     encoding="utf-8") as fh:
        fh.write(to_toml(params))
    return Explorer(Settings(config=fh.name, **settings))
