"""Architectures: parameter counts, the LSTM contract, and chunk == window equivalences."""

from __future__ import annotations

import pytest
import torch

from training.models import ARCHITECTURES, build_model, config_from_dict, count_parameters
from training.models.lstm import LSTMConfig, LSTMModel

PAPER_PARAMS = {"mlp": 746_497, "cnn": 69_633, "tcn": 133_953, "transformer": 104_129}


def test_lstm_has_the_papers_parameter_count() -> None:
    assert count_parameters(LSTMModel(LSTMConfig())) == 60_545


@pytest.mark.parametrize(("name", "paper"), sorted(PAPER_PARAMS.items()))
def test_default_sizes_are_within_ten_percent_of_the_paper(name: str, paper: int) -> None:
    n = count_parameters(build_model(name))
    assert abs(n - paper) / paper <= 0.10, f"{name}: {n} vs paper {paper}"


def test_unknown_architecture_lists_valid_names() -> None:
    with pytest.raises(ValueError, match="expected one of mlp, cnn, tcn, transformer, lstm"):
        build_model("gru")
    with pytest.raises(ValueError, match="no field"):
        config_from_dict("lstm", {"layers": 3})


def test_lstm_interface_matches_the_contract() -> None:
    torch.manual_seed(0)
    model = LSTMModel().eval()
    x = torch.randn(3, 20, 24)
    feats, ((h1, c1), (h2, c2)) = model.features(x)
    assert feats.shape == (3, 20, 128)
    assert all(s.shape == (1, 3, 64) for s in (h1, c1, h2, c2))
    torch.testing.assert_close(feats[:, -1, :64], h1[0])
    torch.testing.assert_close(feats[:, -1, 64:], h2[0])
    assert model(x).shape == (3,)
    torch.testing.assert_close(model(x), model.head(feats[:, -1]))


def test_lstm_steps_carrying_state_equal_one_window() -> None:
    torch.manual_seed(0)
    model = LSTMModel().eval()
    x = torch.randn(2, 30, 24)
    with torch.no_grad():
        whole, _ = model.forward_seq(x)
        state, steps = None, []
        for t in range(30):
            y, state = model.forward_seq(x[:, t:t + 1], state)
            steps.append(y)
    torch.testing.assert_close(torch.cat(steps, dim=1), whole, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("name", ["cnn", "tcn"])
def test_causal_models_give_window_outputs_on_a_whole_chunk(name: str) -> None:
    torch.manual_seed(0)
    model = build_model(name).eval()
    R = int(model.receptive_field)
    x = torch.randn(1, R + 40, 24)
    with torch.no_grad():
        seq = model.forward_seq(x)[0]
        for end in (R - 1, R + 10, R + 39):
            win = model(x[:, end - R + 1:end + 1])
            torch.testing.assert_close(win[0], seq[end], rtol=1e-4, atol=1e-5)
        # Causality: changing the future leaves the past unchanged.
        x2 = x.clone()
        x2[:, R + 20:] += 1.0
        torch.testing.assert_close(model.forward_seq(x2)[0, : R + 20], seq[: R + 20])


@pytest.mark.parametrize("name", sorted(ARCHITECTURES))
def test_every_model_maps_windows_to_one_value_each(name: str) -> None:
    model = build_model(name, n_features=18).eval()
    with torch.no_grad():
        assert model(torch.randn(4, 100, 18)).shape == (4,)


def test_transformer_refuses_a_window_that_is_not_whole_patches() -> None:
    with pytest.raises(ValueError, match="multiple of patch"):
        build_model("transformer", T=50, patch=3)
