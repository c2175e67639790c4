"""A study's parts shared with a forked second process: each computed once, in either
process, the results in the order given, the second process's messages and errors passed on,
and a part it dies on computed again here."""

import os
import signal
import time

import pytest

from kitune.tuning.studies._parts import PartBatch


def _part(name, seconds=0.0):
    def compute(say):
        time.sleep(seconds)
        return name, os.getpid()
    return compute


def test_two_processes_share_the_parts_each_once_in_order():
    names = [f"p{j}" for j in range(8)]
    got = PartBatch([(n, _part(n, 0.1)) for n in names], print, workers=2).results()
    assert list(got) == names and [v[0] for v in got.values()] == names
    pids = {v[1] for v in got.values()}
    assert os.getpid() in pids and len(pids) == 2  # both took parts


def test_what_the_processes_share_is_frozen_while_the_second_one_runs():
    """While a batch's second process runs, the objects both processes share are frozen
    (``gc.freeze``: no full collection walks them, which would copy every page they sit on);
    unfrozen when the last batch with a second process closes, a nested one's close leaving
    the outer's frozen. One process freezes nothing, and what the caller froze stays frozen."""
    import gc
    assert gc.get_freeze_count() == 0

    def frozen(say):
        time.sleep(0.2)  # long enough that each process takes one
        return gc.get_freeze_count() > 0, os.getpid()
    outer = PartBatch([("a", _part("a", 0.2)), ("b", _part("b", 0.2))], print, workers=2)
    assert gc.get_freeze_count() > 0
    inner = PartBatch([("x", frozen), ("y", frozen)], print, workers=2).results()
    assert all(f for f, _ in inner.values()) and len({p for _, p in inner.values()}) == 2
    assert gc.get_freeze_count() > 0  # the outer batch's second process still runs
    outer.results()
    assert gc.get_freeze_count() == 0
    outer.close()  # again: nothing to unfreeze twice
    assert PartBatch([("x", frozen)], print, workers=1).results()["x"][0] is False
    mine = [object()]  # the caller's own freeze: left as it is (a frozen object is in no
    gc.freeze()         # generation gc.get_objects lists)
    try:
        PartBatch([("x", frozen), ("y", frozen)], print, workers=2).results()
        assert not any(o is mine for o in gc.get_objects())
    finally:
        gc.unfreeze()
    assert any(o is mine for o in gc.get_objects())


def test_one_process_computes_in_order_here():
    order = []

    def part(name):
        def compute(say):
            order.append(name)
            return name
        return compute
    got = PartBatch([(n, part(n)) for n in "abc"], print, workers=1).results()
    assert got == {"a": "a", "b": "b", "c": "c"} and order == ["a", "b", "c"]


def test_the_second_processs_messages_and_errors_come_back():
    parent = os.getpid()
    said = []

    def talk(say):
        say(f"from {os.getpid() != parent}")
        time.sleep(0.3)   # long enough that this process takes the last part meanwhile
        return 1

    def fail(say):
        raise ValueError("part failed")
    batch = PartBatch([("talk", talk), ("fail", fail), ("last", _part("last", 0.3))],
                      said.append, workers=2)
    with pytest.raises(ValueError, match="part failed"):
        batch.results()
    assert "from True" in said


def test_a_result_that_does_not_pickle_is_an_error_naming_the_part():
    parent = os.getpid()

    def unpicklable(say):
        time.sleep(0.2)
        return (lambda: None) if os.getpid() != parent else "here"
    with pytest.raises(RuntimeError, match=r"^fn: .*lambda"):
        PartBatch([("fn", unpicklable), ("other", _part("other", 0.2))], print,
                  workers=2).results()


def test_a_part_the_second_process_dies_on_is_computed_here():
    parent = os.getpid()

    def dies_there(say):
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        return "here"
    got = PartBatch([("dies", dies_there), ("later", _part("later", 0.3))], print,
                    workers=2).results()
    assert got["dies"] == "here" and got["later"][1] == parent


def test_close_stops_the_second_process_and_removes_its_files():
    batch = PartBatch([("long", _part("long", 60.0)), ("other", _part("other", 60.0))], print,
                      workers=2)
    time.sleep(0.2)
    child, folder = batch._child, batch._folder.name  # the batch's own process and files
    assert child.is_alive() and os.path.isdir(folder)
    batch.close()
    assert not child.is_alive() and not os.path.exists(folder)


@pytest.mark.parametrize("fails", ["Pipe", "start"])
def test_a_second_process_that_cannot_start_leaves_nothing_frozen_or_behind(monkeypatch, fails):
    """The pipe or the fork failing (too many open files, no memory): the error raised, no
    object left frozen and the batch's folder removed."""
    import gc
    import multiprocessing
    import tempfile
    ctx = multiprocessing.get_context("fork")
    made = []

    def fail(*args, **kwargs):
        raise OSError(24, "Too many open files")
    if fails == "Pipe":
        monkeypatch.setattr(type(ctx), "Pipe", lambda self, **kwargs: fail())
    else:
        monkeypatch.setattr(ctx.Process, "start", fail)
    real = tempfile.TemporaryDirectory

    def folder(**kwargs):
        made.append(real(**kwargs))
        return made[-1]
    monkeypatch.setattr(tempfile, "TemporaryDirectory", folder)
    with pytest.raises(OSError, match="Too many open files"):
        PartBatch([("a", _part("a")), ("b", _part("b"))], print, workers=2)
    assert gc.get_freeze_count() == 0
    assert len(made) == 1 and not os.path.exists(made[0].name)


def test_a_proof_that_ends_at_another_gain_has_the_parts_computed_again(monkeypatch):
    """On two processes the second starts on the parts at the gain the proof tries first,
    a step below the optimum; when the proof ends at another gain, those parts are dropped
    and computed at the proven gain: the study is the one computed on one process."""
    from kitune.symbolic import build_actuator_model, preset
    from kitune.tuning.certify import proven_gain, requirement_levels
    from kitune.tuning.studies import _study
    real_parts = _study._parts
    gains = []

    def parts(*args):
        gains.append(args[8])   # k_i
        return real_parts(*args)

    def proof(model, params, domain, requirements, tuned):   # a step of 0.05 %, not 0.1 %
        return proven_gain(model, params, tuned.k_i, domain, requirement_levels(requirements),
                           k_floor=tuned.k_range[0], step=5e-4)
    monkeypatch.setattr(_study, "_parts", parts)
    monkeypatch.setattr(_study, "_proof", proof)
    model, params = build_actuator_model(), preset("bonnaud2015-fig4")
    two = _study.compute_study(model, params, simulate=False, workers=2)
    k_opt = two.tuned.k_i
    assert gains == [k_opt * (1 - 1e-3), k_opt * (1 - 5e-4)] and two.k_i == gains[-1]
    gains.clear()
    one = _study.compute_study(model, params, simulate=False, workers=1)
    assert gains == [k_opt * (1 - 5e-4)]
    _same(one, two)


def _same(a, b, where="study"):
    """Equal field by field, arrays element by element (NaN equal to NaN), run times aside."""
    import dataclasses
    import math

    import numpy as np
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            if f.name not in ("seconds", "search_time_s"):
                _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            _same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for j, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{j}]")
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), where
    elif isinstance(a, float):
        assert a == b or (math.isnan(a) and math.isnan(b)), where
    else:
        assert a == b, where
