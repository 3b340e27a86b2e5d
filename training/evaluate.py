"""Predict validation trials in ADC counts with a trained model, in a chosen mode."""

from __future__ import annotations

from collections.abc import Sequence

from torch import nn

from training.data import Normalisation, TrialData
from training.metrics import TrialPrediction
from training.trainer import predict


def trial_predictions(model: nn.Module, trials: Sequence[TrialData], norm: Normalisation, *,
                      mode: str, T: int, stride: int = 1) -> list[TrialPrediction]:
    """Return per-trial labels and predictions in ADC (mode: stream, conv or window)."""
    preds = predict(model, list(trials), mode, T, stride)
    return [
        TrialPrediction(tr.name, p.t, len(tr), tr.y_adc[p.t], norm.adc(p.y_norm), tr.meta)
        for p, tr in zip(preds, trials, strict=True)
    ]
