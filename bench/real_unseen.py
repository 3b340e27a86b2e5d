"""A condition never seen: the other jaw of another instrument (real data, transformed).

The source of the shared instrument recordings holds conditions that are kept back (another
instrument, the other jaw, another pitch). This script makes one such condition out of a
shared folder, as a mirrored spindle would record it: every signal but time and the rig's
load command negated, the jaw torque's gain changed (``--gain``), the folder renamed
(another instrument, the right jaw, a new pitch). It imports that folder with the same
command as any other, uploads ``--k`` support trials to a running service's
``/adaptations`` and streams the other trials through the served context and through z₀
(a condition without a context), printing both held-out RMSEs. Nothing in the product
knows the transformation: a folder name, a sign and a gain are all it sees.

    tipforce serve &   # a version of the mis-tool schema registered as mis-tool@production
    python bench/real_unseen.py --key $KEY

The recordings are real (O'Neill, Stephens, Kowalewski, RA-L 2018); the sign flip and gain
are ours, so the figures are of real signals under a synthetic transformation.
"""

from __future__ import annotations

import argparse
import lzma
from pathlib import Path

import numpy as np

from client.http import Client
from client.stream import open_stream
from robotio.mistool_import import import_mis_tool
from signals.dataset import Dataset
from signals.trial import read_trial

KEEP = {0, 6}  # time and the rig's load command (column 7) keep their sign
JAW_TORQUE = 5  # column 6: the label


def mirror(src: Path, dst: Path, gain: float) -> None:
    """Write ``src``'s files into ``dst`` as the mirrored spindle with ``gain`` would."""
    dst.mkdir(parents=True, exist_ok=True)
    for f in sorted(src.glob("*.TXT.xz")):
        out = []
        with lzma.open(f, "rt") as fh:
            lines = fh.read().splitlines()
        for line in lines:
            if line.startswith("%") or not line.strip():
                out.append(line)
                continue
            v = line.split(",")
            for i in range(len(v)):
                if i not in KEEP:
                    v[i] = repr(-float(v[i]) * (gain if i == JAW_TORQUE else 1.0))
            out.append(",".join(v))
        with lzma.open(dst / f.name, "wt") as g:
            g.write("\n".join(out) + "\n")


def main() -> None:
    """Mirror, import, adapt over the service, and print held-out RMSEs."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shared", type=Path,
                    default=Path("../shared/data/real/mis-tool/Tool_4_Maryland_L_Pitch_3"))
    ap.add_argument("--work", type=Path, default=Path("runs/unseen"))
    ap.add_argument("--name", default="Tool_5_Maryland_R_Pitch_1")
    ap.add_argument("--gain", type=float, default=1.25)
    ap.add_argument("--url", default="http://127.0.0.1:8000")
    ap.add_argument("--key", required=True, help="a write key (tipforce keys create)")
    ap.add_argument("--model", default="mis-tool")
    ap.add_argument("--support", default="000,011,102,113,003",
                    help="trial names to upload (the rest are held out)")
    args = ap.parse_args()

    mirror(args.shared, args.work / "src" / args.name, args.gain)
    import_mis_tool(args.work / "src", args.work / "data")
    ds = Dataset(args.work / "data")
    (labels,) = ds.contexts()
    entries = ds.select(context=labels)
    chosen = set(args.support.split(","))
    support = [ds.root / e.file for e in entries if Path(e.file).stem in chosen]
    held = [e for e in entries if Path(e.file).stem not in chosen]
    with Client(args.url, api_key=args.key) as tf:
        job = tf.adapt(support, model=f"{args.model}@production", context=labels)
    print(f"{args.name} (labels {labels}): {job['decision']} — {job['reason']}")
    unknown = {**labels, "condition": "never_adapted"}  # answered with z₀
    rmse: dict[str, list[float]] = {"served context": [], "z₀": []}
    for e in held:
        trial = read_trial(ds.root / e.file)
        x, y = trial.features(), trial.label()
        for name, ctx in (("served context", labels), ("z₀", unknown)):
            with open_stream(args.url, args.model, context=ctx, api_key=args.key) as s:
                est = s.send(x)
            rmse[name].append(float(np.sqrt(np.mean((est.value - y) ** 2))))
    unit = ds.schema.label.unit
    print(f"\n{len(held)} held-out trials, {len(support)} support; streamed RMSE in {unit}")
    print("| answered with | mean | worst trial |")
    print("|---|---|---|")
    for name, v in rmse.items():
        print(f"| {name} | {np.mean(v):.2f} | {np.max(v):.2f} |")


if __name__ == "__main__":
    main()
