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
