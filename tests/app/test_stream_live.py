"""The live board's ring of recent estimates (what the dashboard's live panel reads)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.streaming.live import LiveBoard, LiveRows, LiveStream


@pytest.mark.parametrize("sizes", [[10] * 9, [10, 40, 7, 25, 3], [1] * 60])
def test_ring_keeps_the_newest_samples_in_order(sizes: list[int]) -> None:
    s = LiveStream(id="a", model="m@1", context="c", mode="stateful", label="", capacity=25)
    sent = np.arange(sum(sizes), dtype=np.float32)
    pos = 0
    for n in sizes:
        s.record(sent[pos:pos + n], 2 * sent[pos:pos + n] if n % 2 else None)
        pos += n
    first, est, fsr = s.since(0)
    assert first == max(0, len(sent) - 25)
    np.testing.assert_array_equal(est, sent[first:])
    assert s.count == len(sent)
    later, tail, _ = s.since(len(sent) - 3)
    assert later == len(sent) - 3
    np.testing.assert_array_equal(tail, sent[-3:])
    assert fsr.shape == est.shape


def test_board_lists_and_forgets_streams() -> None:
    board = LiveBoard(capacity=10)
    board.add(id="x", model="m@1", context="baseline", mode="stateful", label="r1")
    board.add(id="y", model="m@1", context="baseline", mode="window", label="r2")
    assert [s.label for s in board.list()] == ["r1", "r2"]
    board.remove("x")
    assert board.get("x") is None
    assert board.list()[0].summary()["mode"] == "window"


def test_a_ticks_bulk_write_equals_writing_each_frame_alone() -> None:
    rng = np.random.default_rng(0)
    bulk, alone = LiveRows(6, 25), LiveRows(6, 25)
    sent: list[list[float]] = [[] for _ in range(6)]  # every sample, by slot
    for n in (10, 10, 3, 40, 10):  # 40 > history: only the newest 25 are kept
        slots = rng.choice(6, size=4, replace=False)
        est = rng.standard_normal((4, n)).astype(np.float32)
        bulk.record_many(slots, est, None, now=7.0)
        for slot, row in zip(slots, est, strict=True):
            alone.record(int(slot), row, None, now=7.0)
            sent[slot].extend(row.tolist())
    for slot in range(6):
        a, b = bulk.since(slot, 0), alone.since(slot, 0)
        assert a[0] == b[0] == max(0, len(sent[slot]) - 25)
        np.testing.assert_array_equal(a[1], np.float32(sent[slot][-25:]))
        np.testing.assert_array_equal(a[1], b[1])
        assert np.isnan(a[2]).all()
    np.testing.assert_array_equal(bulk.count, alone.count)
    np.testing.assert_array_equal(bulk.frames, alone.frames)


def test_a_slot_handed_out_again_starts_empty() -> None:
    rows = LiveRows(2, 25)
    rows.record(1, np.arange(30, dtype=np.float32), np.ones(30, np.float32), now=3.0)
    first, est, fsr = rows.since(1, 0)
    assert (first, est[0], est[-1], fsr[0]) == (5, 5.0, 29.0, 1.0)
    rows.clear(1)
    s = LiveStream(id="b", model="m@1", context="c", mode="stateful", label="",
                   capacity=25, rows=rows, slot=1)
    assert (s.count, s.frames) == (0, 0)
    assert s.since(0)[1].size == 0
    assert abs(s.last_seen - time.time()) < 5
