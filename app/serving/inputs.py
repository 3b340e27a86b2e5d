"""What a window must be to be served, and the flag for values far from the training data.

The window policy (in every version's metadata, ``parameters.window_policy``): a window
has T ≥ the version's declared ``window_t`` samples. The FiLM LSTM reads any T, but its
state has not settled over fewer samples than it was exported for, so a shorter window is
refused (400) with the window it needs; longer windows are served (more history). A
stream carries the state between frames instead.

Values far outside the training data are flagged, not refused: a window with any input
more than ``OOD_SIGMA`` training standard deviations from the training mean is counted in
the answer's ``out_of_distribution`` parameters (the estimate of such a window is an
extrapolation: an LSTM saturates, so 1e30 gives a constant).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from registry.errors import InvalidError
from registry.services import ModelVersion

F32 = NDArray[np.float32]
OOD_SIGMA = 10.0  # training standard deviations from the training mean
MAX_OOD_CHANNELS = 8  # named in the answer; the count says how many windows


def window_policy(version: ModelVersion) -> dict[str, Any]:
    """Return the window policy as the metadata states it."""
    return {"rule": "T >= window_t", "min_t": version.window_t, "max_t": None,
            "shorter": "refused (400)", "ood_sigma": OOD_SIGMA}


def check_window(version: ModelVersion, x: F32, *, max_batch: int, max_values: int) -> None:
    """Raise InvalidError unless x is a finite (B, T, F) batch that this version serves."""
    n_features = len(version.features)
    if x.ndim != 3 or x.shape[2] != n_features or x.shape[0] < 1 or x.shape[1] < 1:
        names = ", ".join(f.name for f in version.features)
        raise InvalidError(f"input shape {list(x.shape)} is not [B, T, {n_features}] "
                           f"(B ≥ 1 windows of T ≥ 1 samples of {version.ref}'s "
                           f"{n_features} inputs {names})")
    if x.shape[1] < version.window_t:
        raise InvalidError(
            f"input windows have T={x.shape[1]} samples; {version.ref} declares a window of "
            f"{version.window_t} samples (its metadata's window_policy: T >= window_t). Send "
            f"at least {version.window_t} samples per window, or stream the samples "
            f"(WS /v2/models/{version.name}/stream), which carries the state between frames",
            t=int(x.shape[1]), window_t=version.window_t)
    if x.shape[0] > max_batch or x.size > max_values:
        raise InvalidError(f"batch of {x.shape[0]} windows ({x.size} values) exceeds the "
                           f"limit of {max_batch} windows or {max_values} values; "
                           "split the request")
    if not np.isfinite(x).all():
        b, t, f = (int(i[0]) for i in np.nonzero(~np.isfinite(x)))
        raise InvalidError(f"input has NaN or infinite values, first at window {b}, "
                           f"sample {t}, feature {version.features[f].name!r}")


def out_of_distribution(version: ModelVersion, x: F32) -> dict[str, str | int | float | bool]:
    """Return the answer's flag for inputs far outside the training data (B, T, F)."""
    mean = np.asarray(version.normalisation.x_mean, np.float32)
    std = np.asarray(version.normalisation.x_std, np.float32)
    # One float32 pass for the common case (nothing far); the distances only when flagged.
    if not (np.abs(x - mean) > OOD_SIGMA * std).any():
        return {"out_of_distribution": False}
    # (B, F): the largest distance per window and channel, in standard deviations.
    sigma = (np.abs(x.astype(np.float64) - mean) / std).max(axis=1)
    far = sigma > OOD_SIGMA
    channels = [version.features[j].name for j in np.flatnonzero(far.any(axis=0))]
    return {"out_of_distribution": True, "ood_windows": int(far.any(axis=1).sum()),
            "ood_channels": ",".join(channels[:MAX_OOD_CHANNELS]),
            "ood_max_sigma": float(f"{sigma.max():.4g}")}
