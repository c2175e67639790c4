"""Compiled kernels: CasADi Functions turned into C by gcc once, kept on disk, loaded again.

A kernel's file name is a digest of its generated C source, the compiler's version, the
flags and CasADi's version, so a changed graph or compiler gives a new file and a repeated
command loads the old one without compiling (and without gcc on the PATH).
"""

import functools
import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile

import casadi as ca

__all__ = ["cache_dir", "compiled", "compiler_available"]

_FLAGS = ("-O3", "-fPIC", "-shared")


def cache_dir():
    """Where compiled kernels are kept: ``$KITUNE_CACHE_DIR``, else ``$XDG_CACHE_HOME/kitune``,
    else ``~/.cache/kitune``.

    Returns
    -------
    pathlib.Path
    """
    if os.environ.get("KITUNE_CACHE_DIR"):
        return pathlib.Path(os.environ["KITUNE_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "kitune"


@functools.cache
def _compiler_version():
    gcc = shutil.which("gcc")
    if gcc is None:
        return None
    res = subprocess.run([gcc, "--version"], capture_output=True, text=True, check=False)
    return res.stdout.splitlines()[0] if res.returncode == 0 and res.stdout else None


def compiler_available():
    """Whether gcc is on the PATH to compile new kernels.

    Returns
    -------
    bool
    """
    return _compiler_version() is not None


def _path(function):
    cg = ca.CodeGenerator(f"{function.name()}.c")
    cg.add(function)
    source = cg.dump()
    key = "\n".join([source, _compiler_version() or "no compiler", " ".join(_FLAGS),
                     ca.__version__])
    digest = hashlib.sha256(key.encode()).hexdigest()[:20]
    return cache_dir() / f"{function.name()}-{digest}.so", source


def compiled(function):
    """``function`` as a compiled external Function, from the disk cache or built into it.

    Parameters
    ----------
    function : casadi.Function
        Any Function CasADi can generate C code for.

    Returns
    -------
    casadi.Function or None
        The compiled Function; None when it is not cached and gcc is not available or fails
        (the caller then keeps the interpreted one).
    """
    path, source = _path(function)
    if not path.exists():
        if not compiler_available():
            return None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
                c_file = pathlib.Path(tmp) / f"{function.name()}.c"
                c_file.write_text(source)
                so = pathlib.Path(tmp) / path.name
                subprocess.run([shutil.which("gcc"), *_FLAGS, str(c_file), "-o", str(so), "-lm"],
                               check=True, capture_output=True)
                os.replace(so, path)  # atomic: a concurrent process sees all of it or none
        except (OSError, subprocess.CalledProcessError):
            return None
    return ca.external(function.name(), str(path))
