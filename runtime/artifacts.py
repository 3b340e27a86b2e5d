"""Description of an exported artifact set: graph files, tensor names and shapes, digests.

Torch-free: the registry and the server read ``artifacts.json`` through this module.
Shapes use symbolic names for dynamic axes (``"B"``, ``"T"``, ``"N"``). The h/c pairing
of the streaming graphs is explicit (``state_pairs``): never pair states by sorting
their names (Triton #8586 swapped states whose names sort differently).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from signals.errors import TipforceError
from signals.schema import SignalSchema
from signals.swab import SWAB

SCHEMA = "tipforce.artifacts/1"
SPEC_FILE = "artifacts.json"
HEAD_FILE = "film_head.npz"
GRAPHS = ("window", "window_z", "step", "encoder", "encoder_step", "head", "film")

Shape = list[int | str]


class ArtifactError(TipforceError, ValueError):
    """An artifact set is incomplete, altered, or does not match its description."""


@dataclass(frozen=True)
class TensorSpec:
    """One graph input or output."""

    name: str
    shape: Shape
    dtype: str = "float32"


@dataclass
class GraphSpec:
    """One ONNX file and its interface."""

    file: str
    inputs: list[TensorSpec]
    outputs: list[TensorSpec]
    doc: str = ""
    sha256: str = ""

    def input_names(self) -> list[str]:
        """Return the input names in graph order."""
        return [t.name for t in self.inputs]

    def output_names(self) -> list[str]:
        """Return the output names in graph order."""
        return [t.name for t in self.outputs]


@dataclass(frozen=True)
class StateNames:
    """Names of the per-layer recurrent state tensors (inputs and their outputs)."""

    h_in: tuple[str, str] = ("h1", "h2")
    c_in: tuple[str, str] = ("c1", "c2")
    h_out: tuple[str, str] = ("h1_out", "h2_out")
    c_out: tuple[str, str] = ("c1_out", "c2_out")

    def inputs(self) -> list[str]:
        """Return state input names in graph order h1, c1, h2, c2."""
        return [self.h_in[0], self.c_in[0], self.h_in[1], self.c_in[1]]

    def outputs(self) -> list[str]:
        """Return state output names in graph order h1, c1, h2, c2."""
        return [self.h_out[0], self.c_out[0], self.h_out[1], self.c_out[1]]


@dataclass(frozen=True)
class StatePair:
    """Which output feeds which input on the next call."""

    layer: int
    kind: str  # "h" or "c"
    input: str
    output: str


def state_pairs(names: StateNames) -> list[StatePair]:
    """Return the explicit output → input pairing of the recurrent state."""
    return [
        StatePair(layer=i + 1, kind=k, input=ins[i], output=outs[i])
        for i in range(2)
        for k, ins, outs in (("h", names.h_in, names.h_out), ("c", names.c_in, names.c_out))
    ]


def graph_specs(names: StateNames, *, n_features: int, d_z: int, d_h: int, d_r: int,
                hidden: int) -> dict[str, GraphSpec]:
    """Return every graph's interface (files get their digests at export)."""
    x = TensorSpec("x", ["B", "T", n_features])
    ctx = [TensorSpec("gamma", ["B", d_h]), TensorSpec("beta", ["B", d_h]),
           TensorSpec("readout_w", ["B", d_r]), TensorSpec("readout_b", ["B"])]
    s_in = [TensorSpec(n, ["B", hidden]) for n in names.inputs()]
    s_out = [TensorSpec(n, ["B", hidden]) for n in names.outputs()]
    return {
        "window": GraphSpec("window.onnx", [x, *ctx], [TensorSpec("force", ["B"])],
                            "raw window → force (ADC) at its last sample; γ/β/readout per row"),
        "window_z": GraphSpec("window_z.onnx", [x, TensorSpec("z", ["B", d_z])],
                              [TensorSpec("force", ["B"])],
                              "raw window + context z per row → force (ADC), shared readout"),
        "step": GraphSpec("step.onnx", [x, *s_in, *ctx],
                          [TensorSpec("force", ["B", "T"]), *s_out],
                          "streaming: T samples (T=1 for one step) with h/c in and out"),
        "encoder": GraphSpec("encoder.onnx", [x], [TensorSpec("features", ["B", d_h])],
                             "raw window → context-free LSTM features of its last sample"),
        "encoder_step": GraphSpec("encoder_step.onnx", [x, *s_in],
                                  [TensorSpec("features", ["B", "T", d_h]), *s_out],
                                  "streaming encoder: features at every sample, h/c in and out"),
        "head": GraphSpec("head.onnx", [TensorSpec("features", ["N", d_h]),
                                        *[TensorSpec(t.name, ["N", *t.shape[1:]]) for t in ctx]],
                          [TensorSpec("force", ["N"])], "features + context → force (ADC)"),
        "film": GraphSpec("film.onnx", [TensorSpec("z", ["B", d_z])],
                          [TensorSpec("gamma", ["B", d_h]), TensorSpec("beta", ["B", d_h])],
                          "context z → (γ, β): precompute once per context"),
    }


@dataclass
class ArtifactSet:
    """The description written as ``artifacts.json`` beside the graphs."""

    graphs: dict[str, GraphSpec]
    state_pairs: list[StatePair]
    n_features: int
    feature_names: list[str]
    window: int
    d_z: int
    d_h: int
    d_readout: int
    hidden: int
    z0: list[float]
    normalisation: dict[str, Any]
    head_file: str = HEAD_FILE
    head_sha256: str = ""
    opset: int = 17
    source: dict[str, Any] = field(default_factory=dict)
    schema: str = SCHEMA
    # The signal schema the model was trained on (signals.SignalSchema.to_dict()); None in
    # artifact sets exported before schemas existed: those are swab models.
    signal_schema: dict[str, Any] | None = None
    base_context: dict[str, str] = field(default_factory=dict)  # the regime z₀ stands for

    @property
    def signals(self) -> SignalSchema:
        """Return the model's signal schema (the swab's for older artifact sets)."""
        return SWAB if self.signal_schema is None else SignalSchema.from_dict(self.signal_schema)

    def to_json(self) -> str:
        """Serialise to JSON text."""
        return json.dumps(asdict(self), indent=1, sort_keys=True) + "\n"

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> ArtifactSet:
        """Build from a parsed ``artifacts.json``; raise ArtifactError on a wrong schema."""
        if doc.get("schema") != SCHEMA:
            raise ArtifactError(f"artifact schema {doc.get('schema')!r}, expected {SCHEMA!r}; "
                                "re-export with `tipforce export`")
        doc = dict(doc)
        doc["graphs"] = {
            k: GraphSpec(file=g["file"], doc=g.get("doc", ""), sha256=g.get("sha256", ""),
                         inputs=[TensorSpec(**t) for t in g["inputs"]],
                         outputs=[TensorSpec(**t) for t in g["outputs"]])
            for k, g in doc["graphs"].items()
        }
        doc["state_pairs"] = [StatePair(**p) for p in doc["state_pairs"]]
        return cls(**doc)


def sha256_file(path: Path) -> str:
    """Return the sha256 hex digest of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_spec(root: str | Path, *, verify: bool = True) -> ArtifactSet:
    """Read ``artifacts.json`` and (by default) fail closed on any digest mismatch."""
    root = Path(root)
    path = root / SPEC_FILE
    if not path.exists():
        raise ArtifactError(f"{path} not found: export the model first (`tipforce export`)")
    spec = ArtifactSet.from_dict(json.loads(path.read_text()))
    if verify:
        files = [(g.file, g.sha256) for g in spec.graphs.values()]
        files.append((spec.head_file, spec.head_sha256))
        for name, digest in files:
            f = root / name
            if not f.exists():
                raise ArtifactError(f"{f} listed in {SPEC_FILE} is missing")
            if sha256_file(f) != digest:
                raise ArtifactError(f"{f}: sha256 does not match {SPEC_FILE}; the artifact was "
                                    "altered or partly copied — re-export or re-download it")
    return spec
