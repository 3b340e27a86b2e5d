"""The typed records as stored: JSON types, no empty interval, later keys kept, figures by mode."""

from __future__ import annotations

from registry.contexts.records import Readout, Validation

from .revisions import VALIDATION


def test_a_readout_is_stored_as_json_lists_without_an_empty_interval() -> None:
    stored = Readout(w=(0.5, -0.25), b=2.5).to_json()
    assert stored == {"w": [0.5, -0.25], "b": 2.5}
    assert isinstance(stored["w"], list)
    assert Readout(w=(1.0,), b=0.0, interval_adc=3.5).to_json() == {
        "w": [1.0], "b": 0.0, "interval_adc": 3.5}


def test_a_readouts_later_keys_are_stored_as_json() -> None:
    later = Readout.model_validate({"w": [1.0], "b": 0.0, "basis": ("h", "c")})
    assert later.to_json() == {"w": [1.0], "b": 0.0, "basis": ["h", "c"]}


def test_validation_figures_are_stored_under_their_keys_with_later_ones_as_json() -> None:
    assert VALIDATION.to_json() == {
        "z0": 41.5, "current": 30.25, "z": 12.25, "z+readout": 11.5, "folds": 3,
        "margin": 0.03, "current_trials": 2, "new_on_current_trials": 10.75}
    later = Validation.model_validate({"z0": 1.0, "folds": 3, "margin": 0.1,
                                       "per_fold": (1.0, 2.0)})
    stored = later.to_json()
    assert stored["per_fold"] == [1.0, 2.0]
    assert isinstance(stored["per_fold"], list)
    assert Validation.model_validate(stored).to_json() == stored


def test_the_figure_of_each_fit_mode_and_none_for_another() -> None:
    assert VALIDATION.of("z") == 12.25
    assert VALIDATION.of("z+readout") == 11.5
    assert VALIDATION.of("readout") is None
    assert VALIDATION.of("Z") is None
