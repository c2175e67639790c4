"""A study's independent parts, shared between this process and a forked second one.

The second process is forked (it inherits the model, its compiled functions and the closures
that compute the parts, so nothing is pickled on the way in) and takes parts from the front of
the list while this process takes them from the back; each part is computed once, its result
pickled back through a file (the pipe carries only short messages, so the second process never
waits for this one to read). While the second process runs, the objects both share are frozen
(``gc.freeze``), so neither process's collections copy the pages they sit on. Where forking is
not safe, or with one core, every part is computed here, in order.
"""

import gc
import os
import pickle
import signal
import sys
import tempfile
import threading

__all__ = ["PartBatch", "default_workers"]


def default_workers():
    """The processes a study uses: 2 where this process can fork safely (Linux, no thread but
    this one, two cores or more), else 1.

    Returns
    -------
    int
    """
    if not sys.platform.startswith("linux") or threading.active_count() > 1:
        return 1
    return min(2, len(os.sched_getaffinity(0)))


class PartBatch:
    """Compute named parts, each once, on ``workers`` processes (at most 2).

    Parameters
    ----------
    parts : list of (str, callable)
        Names and the functions of ``say`` (the progress callback) that compute them, the
        longest first: the second process starts at the front.
    say : callable
        The progress callback; the second process's messages are passed on here, in the order
        they arrive.
    workers : int
        2 forks a second process at once; 1 computes everything here (in ``results``).
    """

    def __init__(self, parts, say, workers):
        self._parts, self._say = list(parts), say
        self._results, self._child, self._conn, self._folder = {}, None, None, None
        if workers > 1 and len(self._parts) > 0:
            import multiprocessing
            self._folder = tempfile.TemporaryDirectory(prefix="kitune-parts-")
            _freeze()  # undone by close(), with the folder
            try:
                ctx = multiprocessing.get_context("fork")
                # the next index from the front and from the back, claimed under the lock
                self._ends, self._lock = ctx.RawArray("i", [0, len(self._parts) - 1]), ctx.Lock()
                self._conn, child_end = ctx.Pipe(duplex=False)
                self._child = ctx.Process(target=self._serve, args=(child_end,), daemon=True)
                self._child.start()
            except BaseException:
                self.close()  # unfrozen again, the files removed
                raise
            child_end.close()

    def _claim(self, front):
        with self._lock:
            lo, hi = self._ends
            if lo > hi:
                return None
            if front:
                self._ends[0] = lo + 1
                return lo
            self._ends[1] = hi - 1
            return hi

    def _serve(self, conn):
        """The second process: parts from the front until none is left."""
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C

        def relay(text):
            conn.send(("say", text))
        while (index := self._claim(True)) is not None:
            try:
                kind, value = "result", self._parts[index][1](relay)
            except Exception as err:  # noqa: BLE001 - passed on to the parent, raised there
                kind, value = "error", err
            path = os.path.join(self._folder.name, f"{index}.pickle")
            with open(path, "wb") as f:
                try:
                    pickle.dump(value, f)
                except Exception as err:  # noqa: BLE001 - a result or error that does not pickle
                    f.seek(0)
                    f.truncate()
                    kind = "error"
                    pickle.dump(RuntimeError(f"{self._parts[index][0]}: {err!r}"), f)
            conn.send((kind, index, path))
        conn.close()

    def _drain(self, block):
        """Pass on the second process's messages; with ``block``, until it is done."""
        while self._conn is not None and (block or self._conn.poll()):
            try:
                kind, *rest = self._conn.recv()
            except EOFError:
                self._conn.close()
                self._conn = None
                break
            if kind == "say":
                self._say(rest[0])
            else:
                index, path = rest
                with open(path, "rb") as f:
                    self._results[index] = (kind, pickle.load(f))

    def close(self):
        """Stop the second process if it still runs and remove its files (``results`` does
        this; call it where the results are no longer wanted)."""
        if self._child is not None and self._child.is_alive():
            self._child.terminate()
            self._child.join()
        if self._folder is not None:
            self._folder.cleanup()
            self._folder = None
            _unfreeze()

    def results(self):
        """Every part's result, by name, in the order given.

        Returns
        -------
        dict of str to object

        Raises
        ------
        Exception
            The first error a part raised, in the order given.
        """
        try:
            if self._child is None:
                for index, (_, compute) in enumerate(self._parts):
                    self._results[index] = ("result", compute(self._say))
            else:
                while (index := self._claim(False)) is not None:
                    self._drain(False)
                    self._results[index] = ("result", self._parts[index][1](self._say))
                self._drain(True)
                self._child.join()
                # a part the second process claimed but never sent (it died): computed here
                for index, (_, compute) in enumerate(self._parts):
                    if index not in self._results:
                        self._results[index] = ("result", compute(self._say))
        finally:
            self.close()
        out = {}
        for index, (name, _) in enumerate(self._parts):
            kind, value = self._results[index]
            if kind == "error":
                raise value
            out[name] = value
        return out


#: [batches with a second process running, whether the first of them froze the objects]: the
#: objects that existed when the first was forked stay frozen (``gc.freeze``) until the last
#: is closed; objects the caller froze before are left to the caller.
_FORKED = [0, False]


def _freeze():
    """Before a fork: move every object the collector tracks to its permanent generation, so
    neither process's collections walk them (a full collection writes to every object's
    header, and after a fork each page it touches is copied: 0.1 s per collection, measured
    in a report's page processes)."""
    if _FORKED[0] == 0:
        _FORKED[1] = gc.get_freeze_count() == 0
        if _FORKED[1]:
            gc.freeze()
    _FORKED[0] += 1


def _unfreeze():
    _FORKED[0] -= 1
    if _FORKED[0] == 0 and _FORKED[1]:
        gc.unfreeze()
