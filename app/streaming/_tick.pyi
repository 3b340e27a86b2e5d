"""Types of the compiled tick kernels (app/streaming/_tick.pyx)."""

import numpy as np
from numpy.typing import NDArray

def take_rows(src: NDArray[np.float32], idx: NDArray[np.int64],
              out: NDArray[np.float32]) -> None: ...
def put_rows(dst: NDArray[np.float32], idx: NDArray[np.int64],
             src: NDArray[np.float32]) -> None: ...
def answer_rows(adc: NDArray[np.float32], slots: NDArray[np.int64], seqs: NDArray[np.uint64],
                coeffs: NDArray[np.float64], half_width: NDArray[np.float32],
                newton: NDArray[np.float32], headroom: int = 0
                ) -> tuple[NDArray[np.uint8], NDArray[np.int64]]: ...
def record_rows(est: NDArray[np.float32], fsr: NDArray[np.float32], count: NDArray[np.int64],
                frames: NDArray[np.int64], last_seen: NDArray[np.float64],
                slots: NDArray[np.int64], values: NDArray[np.float32],
                fsr_values: NDArray[np.float32] | None, now: float) -> None: ...
