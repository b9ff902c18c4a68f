"""Ctrl-C in the calls that run with the GIL released: a long ``grasp.plan`` and
``grasp.learn`` of a FIFO that stays quiet raise ``KeyboardInterrupt`` within a moment,
not at the time limit or at the end of the input."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
import time

import pytest

import grasp

#: When the test's SIGINT is sent, and how soon after it the call must have raised.
AFTER, WITHIN = 0.5, 1.0


@contextlib.contextmanager
def ctrl_c(after: float = AFTER):
    """SIGINT to this process ``after`` seconds in (as Ctrl-C sends it); yields a dict
    whose ``"sent"`` is the time it was sent."""
    sent = {}

    def fire():
        sent["sent"] = time.monotonic()
        os.kill(os.getpid(), signal.SIGINT)

    t = threading.Timer(after, fire)
    t.start()
    try:
        yield sent
    finally:
        t.cancel()
        t.join()


def raises_soon(call):
    """``call()`` raises KeyboardInterrupt within WITHIN seconds of the SIGINT."""
    outcome = "returned"
    try:
        with ctrl_c() as sent:
            try:
                call()
            except KeyboardInterrupt:
                outcome = "KeyboardInterrupt"
            except Exception as e:
                outcome = f"{type(e).__name__}: {e}"
            done = time.monotonic()
            time.sleep(0.1)  # a SIGINT still pending is handled here at the latest
    except KeyboardInterrupt:  # handled only after the call: it did not see the signal
        done = time.monotonic()
    assert "sent" in sent, f"the call ended before the SIGINT was sent ({outcome})"
    assert outcome == "KeyboardInterrupt", f"the call ended with {outcome}, {done - sent['sent']:.2f} s after the SIGINT"
    assert done - sent["sent"] < WITHIN, f"KeyboardInterrupt {done - sent['sent']:.2f} s after the SIGINT"


SWITCHES = """(define (domain switches) (:requirements :strips :typing) (:types switch)
  (:predicates (on ?s - switch) (off ?s - switch))
  (:action turn_on :parameters (?s - switch) :precondition (off ?s) :effect (and (on ?s) (not (off ?s))))
  (:action turn_off :parameters (?s - switch) :precondition (on ?s) :effect (and (off ?s) (not (on ?s)))))"""


def switches(n: int) -> str:
    """``n`` switches and a goal that one be both on and off: the relaxation reaches it,
    so the search covers all 2^n states before it proves the problem unsolvable."""
    names = [f"s{i}" for i in range(n)]
    init = " ".join(f"(off {s})" for s in names)
    return f"(define (problem p) (:domain switches) (:objects {' '.join(names)} - switch) (:init {init}) (:goal (and (on s0) (off s0))))"


@pytest.mark.parametrize("optimal", [False, True])
def test_ctrl_c_stops_a_long_plan(optimal):
    # 4 million states: many seconds, well within the limits given.
    raises_soon(lambda: grasp.plan(SWITCHES, switches(22), optimal=optimal, time_limit=60, max_expansions=10**9))
    # The planner is usable afterwards.
    with pytest.raises(grasp.Unsolvable):
        grasp.plan(SWITCHES, switches(3))


def rescue(fifo, after=5.0):
    """Unblocks a reader of ``fifo`` that Ctrl-C did not stop (end of input after ``after``
    seconds), so that a failing test fails instead of hanging."""

    def fire():
        try:
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        except OSError:  # no reader left: nothing to unblock
            pass

    t = threading.Timer(after, fire)
    t.start()
    return t


@pytest.mark.parametrize("writer", ["a quiet writer", "no writer yet"])
def test_ctrl_c_stops_learning_from_a_quiet_fifo(tmp_path, writer):
    fifo = tmp_path / "frames.jsonl"
    os.mkfifo(fifo)
    # With a writer that opens the FIFO and sends nothing, the read waits; without one,
    # the open does.
    w = None
    if writer == "a quiet writer":
        w = subprocess.Popen(["sh", "-c", 'exec 3>"$1"; sleep 5', "sh", str(fifo)])
    r = rescue(fifo)
    try:
        raises_soon(lambda: grasp.learn(fifo))
    finally:
        r.cancel()
        if w is not None:
            w.kill()
            w.wait()
    # Learning from a FIFO that gets its frames still works.
    frames = '{"frame": 0, "objects": [{"label": "hand", "box": [0, 0, 10, 10]}]}\n'
    w = subprocess.Popen(["sh", "-c", 'printf "%s" "$2" > "$1"', "sh", str(fifo), frames])
    r = grasp.learn(fifo)
    w.wait()
    assert r.report["extra"]["inputs"][0]["frames"] == 1
