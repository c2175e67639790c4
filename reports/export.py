"""Writing result files safely: checked up front, written to a temporary file, renamed."""

import functools
import json
import os
import pathlib
import tempfile

import numpy as np

from ..symbolic import OptionError, OutputError

__all__ = ["version", "FIGURE_SUFFIXES", "DATA_SUFFIXES", "WRITER", "check_output_path",
           "written_by_kitune", "write_atomic", "write_figure", "write_table", "write_json"]

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
DATA_SUFFIXES = (".csv", ".json")

#: The writer every result file names in its format's own field (PNG ``Software``, PDF and SVG
#: ``Creator``, the first ``# kitune:`` line of a CSV, ``written_by`` in JSON and MATLAB files):
#: the rule for an existing file (``check_output_path``) reads it.
WRITER = "kitune"


@functools.cache
def version():
    """The installed kitune version, or ``"unknown"`` in a tree never installed (what the
    outputs and ``--version`` name); read once per process.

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


def check_output_path(path, allowed, option="--out", *, replace=True):
    """Refuse, before any work, an output path that cannot be written, or that would replace a
    file kitune did not write.

    One rule for every output: a result file (``--out``, ``-o``, ``--export``) replaces an
    existing file only when kitune wrote that file (``written_by_kitune``: a result of an
    earlier run); a config (``--save``) never replaces one.

    Parameters
    ----------
    path : str or os.PathLike
        The requested output file.
    allowed : sequence of str
        Allowed suffixes, e.g. ``(".png", ".csv")``.
    option : str
        Option name for the message.
    replace : bool
        Whether the output may replace an existing file kitune wrote (False: a config).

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
    if p.exists() and not replace:
        raise OptionError(f"{option} {path}: the file exists; kitune never writes over a "
                          f"config (it may hold your edits): give a new name")
    if p.exists() and not written_by_kitune(p):
        raise OptionError(f"{option} {path}: the file exists and kitune did not write it; "
                          f"kitune replaces only a result file it wrote itself: give a new "
                          f"name, or remove the file")
    if p.exists() and not os.access(p, os.W_OK):
        raise OptionError(f"{option} {path}: file exists and is not writable")
    return p


def written_by_kitune(path):
    """Whether a file names kitune as its writer (``WRITER`` in its format's own field).

    Parameters
    ----------
    path : str or os.PathLike
        An existing file.

    Returns
    -------
    bool
    """
    p = pathlib.Path(path)
    suffix, mark = p.suffix.lower(), WRITER.encode()
    try:
        with open(p, "rb") as fh:
            head = fh.read(1 << 16)
            fh.seek(max(p.stat().st_size - (1 << 16), 0))
            tail = fh.read()
    except OSError:
        return False
    if suffix == ".png":  # a tEXt chunk before the image data
        return head.startswith(b"\x89PNG") and b"Software\x00" + mark in head
    if suffix == ".pdf":  # the document information dictionary, at the end
        return head.startswith(b"%PDF") and b"/Creator (" + mark in tail
    if suffix == ".svg":  # <dc:creator><cc:Agent><dc:title>
        return b"<dc:title>" + mark in head
    if suffix == ".csv":
        return head.startswith(b"# " + mark + b":")
    if suffix == ".json":
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return False
        return isinstance(data, dict) and str(data.get("written_by", "")).startswith(WRITER)
    if suffix == ".mat":
        from scipy.io import loadmat
        try:
            got = loadmat(p, variable_names=["written_by"]).get("written_by")
        except (OSError, ValueError):
            return False
        return got is not None and str(got[0]).startswith(WRITER)
    return False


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
    meta = {"png": {"Software": WRITER}, "pdf": {"CreationDate": None, "Creator": WRITER},
            "svg": {"Date": None, "Creator": WRITER}}[fmt]
    write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=150, metadata=meta))


def write_table(path, header, rows, *, command, meta=None):
    """Write rows as CSV with a header line, atomically; the first line names the command
    (``# kitune: margins``), kitune's mark on the file.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    header : sequence of str
        Column names (with units).
    rows : ndarray, shape (n, len(header))
        Values.
    command : str
        The command that produced it, with the options that shape the table.
    meta : dict, optional
        What else produced it (actuator and its digest, gain, method), written after the
        command as ``# key: value`` comment lines, so that a saved file can be traced back.
    """
    rows = np.asarray(rows, dtype=float)
    lines = [f"# {k}: {json.dumps(v) if not isinstance(v, str) else v}"
             for k, v in {WRITER: command, **(meta or {})}.items()]
    text = "\n".join(lines + [",".join(header)])
    write_atomic(path, lambda tmp: np.savetxt(tmp, rows, delimiter=",", header=text,
                                              comments="", fmt="%.10g"))


def write_json(path, obj):
    """Write an object as JSON (no NaN), atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination.
    obj : dict
        JSON-serialisable data; the file has ``written_by`` first.
    """
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump({"written_by": f"{WRITER} {version()}", **obj}, fh, indent=1,
                      allow_nan=False)
            fh.write("\n")
    write_atomic(path, write)
