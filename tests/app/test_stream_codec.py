"""The tick's batch encoder writes exactly client.wire's estimates messages."""

from __future__ import annotations

import numpy as np
import pytest

from app.streaming.codec import estimates_messages
from client.wire import decode_estimates, encode_estimates


@pytest.mark.parametrize("interval", [False, True])
@pytest.mark.parametrize(("b", "n"), [(1, 1), (3, 10), (17, 64)])
def test_batch_messages_equal_the_reference_encoder(b: int, n: int, interval: bool) -> None:
    rng = np.random.default_rng(b * 100 + n)
    adc, newton, low, high = (rng.standard_normal((b, n)).astype(np.float32) * 300
                              for _ in range(4))
    seqs = rng.integers(0, 2**63, b, dtype=np.uint64)
    out = estimates_messages(seqs, adc, newton, *((low, high) if interval else ()))
    for i in range(b):
        ref = encode_estimates(int(seqs[i]), adc[i], newton[i],
                               (low[i], high[i]) if interval else None)
        assert out[i].tobytes() == ref
        got = decode_estimates(out[i].tobytes())
        assert got.seq == int(seqs[i])
        np.testing.assert_array_equal(got.newton, newton[i])
