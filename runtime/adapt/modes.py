"""What an adaptation may be asked for: the modes, the encodings, the gate's defaults, the fit.

The one definition of the adaptation modes (the API, the jobs and the CLI import these
through ``runtime.adapt``) and ``AdaptConfig``, how one context is fitted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

from signals.errors import TipforceError


class AdaptationError(TipforceError, ValueError):
    """The support trials or the settings cannot give a fit (no labels, wrong k, bad mode)."""

# FitMode: what the solver fits; Mode: what a caller may ask for ("auto" lets the gate's
# cross-validation choose between the two fit modes).
FitMode = Literal["z", "z+readout"]
Mode = Literal["auto", "z", "z+readout"]
Encoding = Literal["stream", "window"]
FIT_MODES: tuple[FitMode, ...] = get_args(FitMode)
MODES: tuple[Mode, ...] = get_args(Mode)
DEFAULT_MODE: Mode = "auto"
DEFAULT_MARGIN = 0.03  # a new revision must beat z₀ and the current one by 3 % (CV RMSE)
CV_TOL = 1e-6  # L-BFGS-B tolerance of the cross-validation folds (see adapt_context)


@dataclass
class AdaptConfig:
    """How a context is fitted."""

    k: int = 5  # support trials used (the first k given)
    mode: FitMode = "z"
    init: Literal["zero", "baseline"] = "zero"
    encoding: Encoding = "stream"  # how the backbone was trained and the server runs
    window: int = 0  # window length for encoding="window" (0: the artifact's)
    max_rows: int = 2000  # labelled samples kept (evenly strided): 300 Hz is oversampled
    l2_z: float = 1e-4
    l2_readout: float = 1e-2
    max_iter: int = 300
    tol: float = 1e-9  # L-BFGS-B relative loss reduction to stop at
