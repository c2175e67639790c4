"""Kernels kept on disk: CasADi Functions turned into C by gcc once, or built and serialised
once, and loaded again.

A compiled kernel's file name is a digest of its generated C source, the flags and CasADi's
version, then one of the compiler's version, so a changed graph or compiler gives a new file
and a repeated command loads the old one without compiling (and, without gcc on the PATH,
the one any gcc built from the same source). A stored Function (``stored``) is named by a
digest of what it is built from, given by its caller, and CasADi's version: loading it takes
a tenth of building it, and it computes the same numbers bit for bit.
"""

import ctypes
import functools
import hashlib
import os
import pathlib
import shutil
import subprocess
import tempfile

import casadi as ca
import numpy as np

__all__ = ["cache_dir", "compiled", "compiler_available", "native", "stored"]

#: -O1: the fit's kernel compiles in 1.4 s instead of 2.5 s at -O3, and runs as fast (the
#: time is in CasADi's calls, not in the arithmetic); no flag lets gcc reorder floating point,
#: and -ffp-contract=off keeps it from fusing a multiply and an add where the machine has FMA
#: (GNU C's default there): a kernel computes what CasADi's interpreter computes, bit for bit.
_FLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")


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


def _stem(function):
    """The C source of ``function`` and the start of its file's name: a digest of the source,
    the flags and CasADi's version."""
    cg = ca.CodeGenerator(f"{function.name()}.c")
    cg.add(function)
    source = cg.dump()
    digest = hashlib.sha256("\n".join([source, " ".join(_FLAGS), ca.__version__]).encode())
    return source, f"{function.name()}-{digest.hexdigest()[:20]}"


def compiled(function, *, build=True):
    """``function`` as a compiled external Function, from the disk cache or built into it.

    Parameters
    ----------
    function : casadi.Function
        Any Function CasADi can generate C code for.
    build : bool
        Compile it when it is not in the cache (False: only load it from there).

    Returns
    -------
    casadi.Function or None
        The compiled Function; None when it is not cached and not built (``build`` False, or
        gcc is not available or fails): the caller then keeps the interpreted one.
    """
    path = _build(function, build=build)
    return None if path is None else ca.external(function.name(), str(path))


def _build(function, *, build=True):
    """The path of ``function``'s shared library in the cache: the one this gcc built, or
    compiled by it now (``build``); without gcc, the one any compiler built. None when there
    is none (or the compiler fails)."""
    source, stem = _stem(function)
    version = _compiler_version()
    if version is None:  # the same source and flags, built where gcc was: the same bits
        try:
            return max(cache_dir().glob(f"{stem}-*.so"), key=lambda f: f.stat().st_mtime,
                       default=None)
        except OSError:  # a file removed meanwhile: none found
            return None
    path = cache_dir() / f"{stem}-{hashlib.sha256(version.encode()).hexdigest()[:8]}.so"
    if not path.exists():
        if not build:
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
    return path


def stored(name, identity, build):
    """A Function from the disk cache, or built and stored there for the next process.

    Parameters
    ----------
    name : str
        The file's prefix.
    identity : str
        Everything the Function is built from (its graph's inputs and the code that builds
        it): its digest, with CasADi's version, names the file.
    build : callable
        Makes the Function (no arguments), when it is not stored or cannot be read.

    Returns
    -------
    casadi.Function
    """
    digest = hashlib.sha256("\n".join([identity, ca.__version__]).encode()).hexdigest()[:20]
    path = cache_dir() / f"{name}-{digest}.casadi"
    if path.exists():
        try:
            return ca.Function.load(str(path))
        except RuntimeError:  # unreadable: built again, and the file replaced
            pass
    function = build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            part = os.path.join(tmp, path.name)
            function.save(part)
            os.replace(part, path)  # atomic: a concurrent process reads all of it or none
    except (OSError, RuntimeError):  # a cache that cannot be written: built each time
        pass
    return function


class NativeFunction:
    """A compiled Function called straight through ctypes: a microsecond a call where
    CasADi's Python call takes tens, for the small functions an ODE solver calls one point at
    a time. Its inputs and outputs are dense numpy arrays over the library's own buffers: set
    ``inputs``, ``run()``, read ``outputs`` (an input keeps its value until it is set again).

    Parameters
    ----------
    function : casadi.Function
        The Function (dense inputs and outputs).
    path : pathlib.Path
        Its compiled library (``kernels._build``).

    Attributes
    ----------
    inputs, outputs : list of ndarray
        One flat array per input and output, in the Function's order (views of the buffers
        the library reads and writes: an output is overwritten by the next run).
    """

    def __init__(self, function, path):
        self._function, self._path = function, path
        self._lib = ctypes.CDLL(str(path))
        name = function.name()
        self._call = getattr(self._lib, name)
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(self._lib, f"{name}_work")(*(ctypes.byref(v) for v in sizes))
        n_arg, n_res, n_iw, n_w = (v.value for v in sizes)
        buffers_in = [(ctypes.c_double * function.nnz_in(i))() for i in range(function.n_in())]
        buffers_out = [(ctypes.c_double * function.nnz_out(i))()
                       for i in range(function.n_out())]
        self.inputs = [np.frombuffer(b, dtype=float) for b in buffers_in]
        self.outputs = [np.frombuffer(b, dtype=float) for b in buffers_out]
        self._arg = (ctypes.POINTER(ctypes.c_double) * max(n_arg, len(buffers_in)))(
            *(ctypes.cast(a, ctypes.POINTER(ctypes.c_double)) for a in buffers_in))
        self._res = (ctypes.POINTER(ctypes.c_double) * max(n_res, len(buffers_out)))(
            *(ctypes.cast(r, ctypes.POINTER(ctypes.c_double)) for r in buffers_out))
        self._iw = (ctypes.c_longlong * max(n_iw, 1))()
        self._w = (ctypes.c_double * max(n_w, 1))()

    def copy(self):
        """The same kernel with buffers of its own (its inputs held apart from this one's).

        Returns
        -------
        NativeFunction
        """
        return NativeFunction(self._function, self._path)

    def run(self):
        """Evaluate the Function at ``inputs`` into ``outputs``."""
        if self._call(self._arg, self._res, self._iw, self._w, 0):
            raise RuntimeError("a compiled kernel failed")


def native(function):
    """``function`` compiled and called through ctypes (``NativeFunction``); None when it
    cannot be compiled or has sparse inputs or outputs (the caller keeps CasADi's call).

    Parameters
    ----------
    function : casadi.Function

    Returns
    -------
    NativeFunction or None
    """
    dense = all(function.sparsity_in(i).is_dense() for i in range(function.n_in())) and all(
        function.sparsity_out(i).is_dense() for i in range(function.n_out()))
    path = _build(function) if dense else None
    return None if path is None else NativeFunction(function, path)
