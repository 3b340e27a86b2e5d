"""Export a FiLM model as the ONNX artifact set the registry and the server load.

Uses the legacy TorchScript exporter (``dynamo=False``, opset 17): the dynamo exporter
froze the batch or time axis in every try on this model (shared docs/serving.md). Each
graph is checked against PyTorch at several (B, T) by tests/training/test_export*.py.
"""

from __future__ import annotations

import json
import logging
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from torch import Tensor

from runtime.artifacts import (
    HEAD_FILE,
    SPEC_FILE,
    ArtifactSet,
    GraphSpec,
    StateNames,
    graph_specs,
    sha256_file,
    state_pairs,
)
from runtime.head_np import FilmHead
from signals.schema import SignalSchema
from signals.swab import SWAB
from training import onnx_graphs as g
from training.film import FiLMModel

log = logging.getLogger(__name__)

OPSET = 17
FEATURE_NAMES_DEFAULT: tuple[str, ...] = ()


class NormalisationLike(Protocol):
    """What export needs of ``training.data.Normalisation``."""

    x_mean: Any
    x_std: Any
    y_mean: float
    y_std: float


def film_head_from_model(model: FiLMModel, norm: NormalisationLike) -> FilmHead:
    """Copy the FiLM projectors and head weights into the numpy FilmHead."""
    parts = g.split_head(model)

    def a(t: Tensor) -> np.ndarray:
        return t.detach().cpu().numpy().astype(np.float64)

    fg, fb = model.film.gamma, model.film.beta
    return FilmHead(
        gamma_w1=a(fg.fc1.weight), gamma_b1=a(fg.fc1.bias), gamma_w2=a(fg.fc2.weight),
        gamma_b2=a(fg.fc2.bias), beta_w1=a(fb.fc1.weight), beta_b1=a(fb.fc1.bias),
        beta_w2=a(fb.fc2.weight), beta_b2=a(fb.fc2.bias), fc_w=a(parts.fc.weight),
        fc_b=a(parts.fc.bias), ln_g=a(parts.norm.weight), ln_b=a(parts.norm.bias),
        readout_w=a(parts.readout.weight[0]), readout_b=float(parts.readout.bias.detach()[0]),
        ln_eps=float(parts.norm.eps), y_mean=float(norm.y_mean), y_std=float(norm.y_std),
        z0=a(model.z0),
    )


_FACTORIES: dict[str, Callable[..., g._Base]] = {
    "window": g.WindowGraph, "window_z": g.WindowZGraph, "step": g.StepGraph,
    "encoder": g.EncoderGraph, "encoder_step": g.EncoderStepGraph, "head": g.HeadGraph,
    "film": g.FiLMGraph,
}


def _example(spec: GraphSpec) -> tuple[Tensor, ...]:
    """Example inputs with B=2, T=5, N=3 (distinct sizes so no axis is confused)."""
    sizes = {"B": 2, "T": 5, "N": 3}
    gen = torch.Generator().manual_seed(0)
    return tuple(
        torch.randn(*[sizes[d] if isinstance(d, str) else d for d in t.shape], generator=gen)
        for t in spec.inputs)


def _export_one(module: g._Base, spec: GraphSpec, path: Path) -> None:
    dyn = {t.name: {i: d for i, d in enumerate(t.shape) if isinstance(d, str)}
           for t in [*spec.inputs, *spec.outputs]}
    module.eval()
    with torch.no_grad(), warnings.catch_warnings():
        # The exporter warns that an LSTM without h0/c0 inputs may not generalise over
        # batch sizes; the parity tests run every graph at several B and T instead.
        warnings.filterwarnings("ignore", message="Exporting a model to ONNX with a batch_size")
        # dynamo=False is deliberate (see the module docstring), so its deprecation notice
        # is expected.
        warnings.filterwarnings("ignore", category=DeprecationWarning,
                                message="You are using the legacy TorchScript")
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"torch\.onnx")
        # nn.LSTM's input-size checks trace as constants (they are); a trace that froze a
        # real axis would fail the multi-shape parity tests.
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)  # type: ignore[attr-defined]
        torch.onnx.export(
            module, _example(spec), str(path), dynamo=False, opset_version=OPSET,
            input_names=spec.input_names(), output_names=spec.output_names(),
            dynamic_axes={k: v for k, v in dyn.items() if v}, do_constant_folding=True)


def _label_graph(path: Path, schema: SignalSchema, feature_names: list[str]) -> None:
    """Name the input channels in the graph's metadata, so any ONNX tool can read them."""
    import onnx

    proto = onnx.load(str(path))
    for key, value in (("tipforce.signal_schema", schema.name),
                       ("tipforce.channels", json.dumps(feature_names)),
                       ("tipforce.label", json.dumps(schema.label.to_dict()))):
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(proto, str(path))


def export_artifacts(model: FiLMModel, norm: NormalisationLike, out_dir: str | Path, *,
                     window: int, feature_names: tuple[str, ...] | list[str] = (),
                     state_names: StateNames | None = None,
                     source: dict[str, Any] | None = None,
                     schema: SignalSchema | None = None,
                     base_context: dict[str, str] | None = None) -> ArtifactSet:
    """Write every graph, ``film_head.npz`` and ``artifacts.json`` into out_dir.

    ``schema`` (default: the swab's) is written into ``artifacts.json`` and each graph's
    metadata; ``feature_names`` must be its inputs (or the subset the model was trained on).
    """
    names_in = list(feature_names) or list((schema or SWAB).feature_names)
    if schema is None:  # an artifact set of the swab era: its features are what it names
        schema = SWAB
    else:
        unknown = [n for n in names_in if n not in schema.feature_names]
        if unknown:
            raise ValueError(f"feature(s) {unknown} are not channels of schema "
                             f"{schema.name!r}")
        if names_in != list(schema.feature_names):  # an ablation: the model's own inputs
            schema = replace(schema, channels=tuple(schema.channel(n) for n in names_in))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = state_names or StateNames()
    model = model.cpu().eval()
    parts = g.split_head(model)
    hidden = int(parts.fc.in_features // 2)
    x_mean = np.asarray(norm.x_mean, dtype=np.float32)
    specs = graph_specs(names, n_features=int(x_mean.shape[0]), d_z=model.cfg.d_z,
                        d_h=model.cfg.d_h, d_r=int(parts.readout.in_features), hidden=hidden)
    for key, spec in specs.items():
        module = _FACTORIES[key](model, x_mean, np.asarray(norm.x_std, dtype=np.float32),
                                 float(norm.y_mean), float(norm.y_std))
        path = out / spec.file
        _export_one(module, spec, path)
        _label_graph(path, schema, names_in)
        spec.sha256 = sha256_file(path)
        log.info("exported %s (%d bytes)", path, path.stat().st_size)
    head = film_head_from_model(model, norm)
    head.save(out / HEAD_FILE)
    art = ArtifactSet(
        graphs=specs, state_pairs=state_pairs(names), n_features=int(x_mean.shape[0]),
        feature_names=list(feature_names) if schema == SWAB else names_in,
        window=int(window), d_z=model.cfg.d_z,
        d_h=model.cfg.d_h, d_readout=int(parts.readout.in_features), hidden=hidden,
        z0=[float(v) for v in model.z0.detach().cpu().numpy()],
        normalisation={"x_mean": x_mean.tolist(),
                       "x_std": np.asarray(norm.x_std, dtype=np.float32).tolist(),
                       "y_mean": float(norm.y_mean), "y_std": float(norm.y_std)},
        head_sha256=sha256_file(out / HEAD_FILE), opset=OPSET, source=dict(source or {}),
        signal_schema=None if schema == SWAB else schema.to_dict(),
        base_context=dict(base_context or {}))
    (out / SPEC_FILE).write_text(art.to_json())
    return art
