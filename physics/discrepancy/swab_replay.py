"""Replays of recordings for the swab nominal and its simulator patch.

``replay`` is one full replay (``physics.replay.replay_trial``); ``Predictor`` replays a
few recordings' measured channel many times over, as the patch search does, and reads
the FSR again from the replayed contact when a candidate changes the FSR stage only.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from physics.trial import LABEL, Trial

#: Sensor-noise switches turned off in the nominal replay unless --effects names them.
NOISE_EFFECTS = ("fsr_noise", "ft_noise")

#: Switches that act in the FSR stage only (the contact chain does not see them).
FSR_STAGE = frozenset({"fsr_hysteresis", "fsr_creep", "fsr_lag", "fsr_noise",
                       "fsr_quantisation", "sponge_friction", "fsr_play", "fsr_turn_on",
                       "fsr_drift", "fsr_saturation", "sponge_loss", "sponge_yield",
                       "fsr_drying"})


def replay(trial: Trial, *, effects: str | None, overrides: Mapping[str, float],
           seed: int | None = None) -> Trial:
    """Replay a recorded trial through the simulator with the given effect switches.

    Without ``seed`` the recording's own seed is used (a simulated trial's texture and
    F/T drift come back; a real recording has none and gets seed 0).
    """
    from physics.params import parse_effects
    from physics.replay import replay_trial

    return replay_trial(trial, overrides=dict(overrides), effects=parse_effects(effects),
                        seed=seed)


def nominal_effects(effects: str | None) -> str:
    """Return the switches of the nominal replay: sensor noise off unless named explicitly.

    A prediction carries no noise of its own; left in, the diagnosis would find that
    low-passing the prediction "helps" by averaging the replay's noise away.
    """
    named = parse_names(effects)
    quiet = [f"-{e}" for e in NOISE_EFFECTS if e not in named]
    return ",".join([*(effects or "").split(","), *quiet]).strip(",")


def parse_names(effects: str | None) -> set[str]:
    """Return the effect names an ``--effects`` string mentions."""
    return {tok.strip().lstrip("+-") for tok in (effects or "").split(",") if tok.strip()}


def switch_text(switches: Mapping[str, bool]) -> str:
    """Return switches as ``+a,-b`` text."""
    return ",".join(("+" if on else "-") + k for k, on in sorted(switches.items()))


class Predictor:
    """Replays of some recordings' measured channel; FSR-only changes reuse the contact."""

    def __init__(self, recs: list[Trial], measured: str) -> None:
        self.recs, self.measured = recs, measured
        self._contacts: dict[tuple[int, str], object] = {}
        self.replays = 0

    def __call__(self, effects: str | None, overrides: Mapping[str, float]) -> np.ndarray:
        """Return the stacked noise-free replay of the measured channel."""
        from physics.params import parse_effects
        from physics.replay import ContactReplay, replay_contact, replay_fsr

        text = nominal_effects(effects)
        if self.measured != LABEL:
            self.replays += len(self.recs)
            return np.concatenate([replay(r, effects=text, overrides=overrides)
                                   .frame[self.measured].to_numpy(dtype=np.float64)
                                   for r in self.recs])
        sw = parse_effects(text)
        contact_sw = {k: v for k, v in sw.items() if k not in FSR_STAGE}
        contact_set = {k: v for k, v in overrides.items() if not k.startswith("fsr.")}
        key = f"{sorted(contact_sw.items())}|{sorted(contact_set.items())}"
        out = []
        for i, rec in enumerate(self.recs):
            state = self._contacts.get((i, key))
            if not isinstance(state, ContactReplay):
                state = replay_contact(rec, overrides=contact_set, effects=contact_sw)
                self._contacts[(i, key)] = state
                self.replays += 1
            out.append(replay_fsr(rec, state, overrides=overrides, effects=sw))
        return np.concatenate(out)
