"""What ``adapt_context`` refuses, encodes and strides, and what its outcome and log report."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from runtime.adapt import AdaptationError, AdaptConfig, adapt_context
from signals import Trial
from tests.runtime.adapt.builders import (
    ENCODE_SECONDS,
    LABEL,
    WINDOW,
    Clock,
    FakeRuntime,
    labelled_trials,
    shifted_z,
)


def refused(rt: FakeRuntime, trials: list[Trial], match: str, **kw: object) -> AdaptationError:
    with pytest.raises(AdaptationError, match=match) as caught:
        adapt_context(rt, trials, **kw)  # type: ignore[arg-type]
    assert isinstance(caught.value, ValueError)
    return caught.value


def test_an_unknown_mode_is_refused_naming_the_modes(rt: FakeRuntime) -> None:
    refused(rt, labelled_trials(rt, 2), r"unknown adaptation mode 'zz'; expected one of "
            r"\('auto', 'z', 'z\+readout'\)", mode="zz")


@pytest.mark.parametrize("margin", [-0.01, 1.0, 1.5])
def test_a_margin_outside_zero_to_one_is_refused(rt: FakeRuntime, margin: float) -> None:
    refused(rt, labelled_trials(rt, 2), rf"margin must be in \[0, 1\); got {margin}",
            margin=margin)


def test_a_zero_margin_is_allowed(rt: FakeRuntime) -> None:
    out = adapt_context(rt, labelled_trials(rt, 2, shifted_z(rt)), margin=0.0)
    assert out.validation.margin == 0.0
    assert out.reason.endswith("; margin 0%")


def test_no_trials_are_refused(rt: FakeRuntime) -> None:
    refused(rt, [], r"^adaptation needs at least one labelled support trial$")


def test_digests_must_name_every_trial(rt: FakeRuntime) -> None:
    refused(rt, labelled_trials(rt, 2), r"got 1 digests for 2 trials", digests=["a" * 64])
    out = adapt_context(rt, labelled_trials(rt, 2), digests=["a" * 64, "b" * 64])
    assert out.validation.folds == 2


@pytest.mark.parametrize("unlabel", ["nan", "missing"])
def test_a_trial_without_labelled_samples_is_refused_by_index(rt: FakeRuntime,
                                                             unlabel: str) -> None:
    trials = labelled_trials(rt, 3)
    if unlabel == "nan":
        trials[1].frame[LABEL] = np.nan
    else:
        trials[1] = Trial(frame=trials[1].frame.drop(columns=[LABEL]))
    refused(rt, trials, r"support trial 1 has no labelled samples \(`grip` column\)")


def test_a_trial_with_one_labelled_sample_is_used(rt: FakeRuntime) -> None:
    trials = labelled_trials(rt, 3, shifted_z(rt))
    trials[1].frame.loc[1:, LABEL] = np.nan
    out = adapt_context(rt, trials, mode="z")
    assert out.n_rows == 81
    assert out.validation.folds == 3


@pytest.mark.parametrize(("max_rows", "rows"), [(0, 60), (1000, 60), (60, 60), (25, 21), (1, 3)])
def test_labelled_samples_are_strided_to_max_rows(rt: FakeRuntime, max_rows: int,
                                                  rows: int) -> None:
    trials = labelled_trials(rt, 3, shifted_z(rt))
    for t in trials:  # half of each trial is unlabelled: only the 20 labelled count
        t.frame.loc[::2, LABEL] = np.nan
    out = adapt_context(rt, trials, mode="z", cfg=AdaptConfig(max_rows=max_rows))
    assert out.n_rows == rows


def test_trials_are_streamed_by_default(rt: FakeRuntime) -> None:
    adapt_context(rt, labelled_trials(rt, 2), cfg=AdaptConfig(encoding="window"))
    assert len(rt.streamed) == 1
    assert rt.streamed[0].shape == (2, 40, 3)
    assert rt.windows == []


def test_window_encoding_uses_the_artifacts_window(rt: FakeRuntime) -> None:
    out = adapt_context(rt, labelled_trials(rt, 2), encoding="window")
    assert rt.streamed == []
    assert [w.shape for w in rt.windows] == [(40, WINDOW, 3)] * 2
    assert out.n_rows == 80


def test_the_outcome_reports_its_time_and_the_log_line_the_decision(
        rt: FakeRuntime, clock: Clock, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger="runtime.adapt.gate")
    out = adapt_context(rt, labelled_trials(rt, 3, shifted_z(rt)))
    assert out.seconds == ENCODE_SECONDS  # one batched encoder pass; the fits take no time
    [record] = [r for r in caplog.records if r.name == "runtime.adapt.gate"]
    assert record.levelno == logging.INFO
    message = record.getMessage()
    assert message.startswith("gated adaptation (auto → z, K=3): accepted — ")
    assert out.reason in message
    assert message.endswith(" in 3.000 s")
