"""The live board's ring of recent estimates (what the dashboard's live panel reads)."""

from __future__ import annotations

import numpy as np
import pytest

from app.streaming.live import LiveBoard, LiveStream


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
