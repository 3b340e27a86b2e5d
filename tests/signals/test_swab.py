"""The built-in swab schema is the paper's 24 inputs in their groups, as physics.trial has them."""

from __future__ import annotations

from physics import trial as physics_trial
from signals.swab import SWAB


def test_swab_features_are_the_trial_format_features() -> None:
    assert SWAB.feature_names == physics_trial.FEATURES
    assert len(SWAB.feature_names) == 24
    assert SWAB.columns == physics_trial.COLUMNS


def test_swab_groups_are_the_feature_groups() -> None:
    assert SWAB.groups() == physics_trial.FEATURE_GROUPS
    assert list(SWAB.groups()) == ["position", "velocity", "torque", "ft"]


def test_swab_label_rate_and_context_labels() -> None:
    assert (SWAB.label.name, SWAB.label.unit) == ("fsr", "ADC counts")
    assert SWAB.sample_rate_hz == 300.0
    assert SWAB.context_labels == ("surface", "tool")
    assert SWAB.units == physics_trial.UNITS
    assert SWAB.context_key({"tool": "standard", "surface": "wood"}) == (
        "surface=wood,tool=standard")
