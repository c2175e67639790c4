"""Writing result files safely: checked up front, written to a temporary file, renamed."""

import json
import os
import pathlib
import tempfile

import numpy as np

from ..symbolic import OptionError, OutputError

__all__ = ["version", "FIGURE_SUFFIXES", "DATA_SUFFIXES", "check_output_path", "write_atomic",
           "write_figure", "write_table", "write_json"]

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
DATA_SUFFIXES = (".csv", ".json")


def version():
    """The installed kitune version, or ``"unknown"`` in a tree never installed (what the
    outputs and ``--version`` name).

    Returns
    -------
    str
    """
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version
    try:
        return dist_version("kitune")
    except PackageNotFoundError:
        return "unknown"


def check_output_path(path, allowed, option="--out"):
    """Refuse, before any work, an output path that cannot be written.

    Parameters
    ----------
    path : str or os.PathLike
        The requested output file.
    allowed : sequence of str
        Allowed suffixes, e.g. ``(".png", ".csv")``.
    option : str
        Option name for the message.

    Returns
    -------
    pathlib.Path
    """
    p = pathlib.Path(path)
    if p.suffix.lower() not in allowed:
        raise OptionError(f"{option} {path}: unknown file type {p.suffix or '(none)'!r}; "
                          f"use one of {', '.join(allowed)}")
    if p.is_dir():
        raise OptionError(f"{option} {path}: is a directory")
    parent = p.parent if str(p.parent) else pathlib.Path(".")
    if not parent.is_dir():
        raise OptionError(f"{option} {path}: folder {parent} does not exist")
    try:  # the only reliable test: create (and remove) a file there
        fd, probe = tempfile.mkstemp(prefix=f".{p.name}.", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OptionError(f"{option} {path}: folder {parent} is not writable "
                          f"({err.strerror})") from None
    if p.exists() and not os.access(p, os.W_OK):
        raise OptionError(f"{option} {path}: file exists and is not writable")
    return p


def write_atomic(path, write):
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it into place.

    A failure leaves an existing ``path`` untouched and no temporary file behind; a failure
    of the file system (a full disk) becomes an ``OutputError`` that names the file.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    write : callable
        Writes the content to the path it is given.
    """
    path = pathlib.Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix,
                                   dir=path.parent if str(path.parent) else ".")
    except OSError as err:
        raise OutputError(f"cannot write {path}: {err.strerror}") from err
    os.close(fd)
    try:
        write(tmp)
        if path.exists():  # keep the mode of the file it replaces
            os.chmod(tmp, path.stat().st_mode & 0o7777)
        else:  # mkstemp makes 0600; give the usual umask-based mode
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as err:
        _discard(tmp)
        kept = "the existing file is unchanged" if path.exists() else "nothing written"
        raise OutputError(f"cannot write {path}: {err.strerror or err}; {kept}") from err
    except BaseException:
        _discard(tmp)
        raise


def _discard(tmp):
    if os.path.exists(tmp):
        os.unlink(tmp)


def write_figure(fig, path):
    """Save a matplotlib figure atomically (format from the suffix, no creation date).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike
        Destination (.png, .pdf or .svg).
    """
    fmt = pathlib.Path(path).suffix.lower().lstrip(".")
    meta = {"png": {"Software": None}, "pdf": {"CreationDate": None},
            "svg": {"Date": None}}[fmt]
    write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=150, metadata=meta))


def write_table(path, header, rows, *, meta=None):
    """Write rows as CSV with a header line, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    header : sequence of str
        Column names (with units).
    rows : ndarray, shape (n, len(header))
        Values.
    meta : dict, optional
        What produced the table (command, actuator and its digest, gain, method), written
        first as ``# key: value`` comment lines, so that a saved file can be traced back.
    """
    rows = np.asarray(rows, dtype=float)
    lines = [f"# {k}: {json.dumps(v) if not isinstance(v, str) else v}"
             for k, v in (meta or {}).items()]
    text = "\n".join(lines + [",".join(header)])
    write_atomic(path, lambda tmp: np.savetxt(tmp, rows, delimiter=",", header=text,
                                              comments="", fmt="%.10g"))


def write_json(path, obj):
    """Write an object as JSON (no NaN), atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    obj : object
        JSON-serialisable data.
    """
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(obj, fh, indent=1, allow_nan=False)
            fh.write("\n")
    write_atomic(path, write)
