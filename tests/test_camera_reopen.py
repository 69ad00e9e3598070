"""A live camera that drops out is reopened: the backoff schedule on a simulated clock, the
pairing reset, the node with cameras that hang, fail to reopen and come back, and a real node
process reading two live streams (named pipes fed like a camera, frame by frame at 20 Hz) one
of which is unplugged and plugged back in."""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cambio import messages as m
from cambio.cameras.reopen import MAX_REOPEN_S, Reopening, reopen_delay
from cambio.cameras.sources import Frame, Source, SourceError
from cambio.cameras.stamping import Pairer, Stamped
from cambio.messages import topics
from cambio.runtime import GraphClient
from tests.support import footage
from tests.support.graph import HandGraph

# --- the schedule --------------------------------------------------------------------------


@pytest.mark.parametrize(("first", "cap"), [(0.5, 8.0), (0.01, 600.0), (3.0, 3.0), (0.3, 1.0),
                                            (600.0, 600.0), (1e-9, 1e-9)])
def test_each_wait_doubles_from_the_first_up_to_the_cap(first, cap):
    waits = [reopen_delay(k, first, cap) for k in range(1, 80)]
    expected, w = [], first
    for _ in range(79):
        expected.append(min(w, cap))
        w *= 2.0
    assert waits == pytest.approx(expected, rel=1e-12)
    assert waits[0] == first and waits[-1] == cap
    assert all(b >= a for a, b in zip(waits, waits[1:], strict=False))
    # the cap holds however many attempts failed (no overflow)
    assert reopen_delay(10**9, first, cap) == cap


@pytest.mark.parametrize(("first", "cap", "message"), [
    (0.0, 1.0, "first wait must be a finite number of seconds in (0, 600]"),
    (-1.0, 1.0, "first wait"),
    (math.nan, 1.0, "first wait"),
    (math.inf, math.inf, "first wait"),
    (1e300, 1e300, "first wait"),
    (0.5, math.nan, "longest wait"),
    (0.5, MAX_REOPEN_S * 1.0001, "longest wait"),
    (2.0, 1.0, "the longest wait (1 s) is shorter than the first (2 s)"),
    (True, 1.0, "first wait"),
])
def test_a_bad_backoff_is_refused_naming_what(first, cap, message):
    with pytest.raises(ValueError, match="reopening backoff") as err:
        reopen_delay(1, first, cap)
    assert message in str(err.value)
    with pytest.raises(ValueError, match="reopening backoff"):
        Reopening("unplugged", first, cap, 0.0)


@pytest.mark.parametrize("attempt", [0, -1, -(10**12), 1.0, True, None])
def test_attempts_are_counted_from_one(attempt):
    with pytest.raises(ValueError, match="attempts are counted from 1"):
        reopen_delay(attempt, 0.5, 8.0)


def test_reopening_on_a_simulated_clock():
    """Dropped at 100 s: the first attempt is due at 100.5 s, each failure doubles the wait
    (from the failure) up to 2 s; the reason says the attempts and the next try."""
    r = Reopening("no frame (unplugged or stopped)", 0.5, 2.0, 100.0)
    assert not r.due(100.0) and not r.due(100.49) and r.due(100.5)
    assert r.describe(100.2) == ("no frame (unplugged or stopped); down for 0.2 s, next "
                                 "attempt in 0.3 s")
    now, starts = 100.5, []
    for k in range(1, 6):
        assert r.due(now) and not r.due(now - 1e-6)
        r.start(now)
        starts.append(now)
        assert r.attempts == k and not r.due(now + 1e6)  # one attempt at a time
        assert f"reopening (attempt {k}, for 0.1 s)" in r.describe(now + 0.1)
        with pytest.raises(RuntimeError, match="already under way"):
            r.start(now)
        now += 0.25  # the attempt fails after 0.25 s
        r.failed("OpenCV cannot open it", now)
        assert f"attempt {k} failed (OpenCV cannot open it)" in r.describe(now)
        now = r.next_at
    gaps = [b - a for a, b in zip(starts, starts[1:], strict=False)]
    assert gaps == pytest.approx([0.25 + 1.0, 0.25 + 2.0, 0.25 + 2.0, 0.25 + 2.0])
    with pytest.raises(RuntimeError, match="no attempt is under way"):
        r.failed("again", now)


def test_frames_before_a_reset_are_never_paired_with_frames_after_it():
    pairer: Pairer[str] = Pairer(0.02)
    for k in range(3):
        pairer.add("left", Stamped(1.0 + 0.05 * k, f"L{k}"))
        pairer.add("right", Stamped(1.0 + 0.05 * k + 0.004, f"R{k}"))
    assert pairer.pop()[0].item == "L0"
    pairer.add("left", Stamped(1.2, "L-late"))  # the last left frame before the drop
    pairer.reset()
    assert pairer.dropped == 5  # L1, L2, L-late, R1, R2
    assert not pairer.queues["left"] and not pairer.queues["right"]
    pairer.add("right", Stamped(1.205, "R-after"))
    assert pairer.pop() is None
    pairer.add("left", Stamped(1.21, "L-after"))
    a, b = pairer.pop()
    assert (a.item, b.item) == ("L-after", "R-after")
