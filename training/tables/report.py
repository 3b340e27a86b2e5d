"""Markdown for the reproduction tables, with the paper's numbers beside ours."""

from __future__ import annotations

from pathlib import Path
from typing import Any

# The paper's numbers (real UR5e data, i9-13900H); shown for comparison, never used.
PAPER_T1 = {"mlp": (746_497, 0.086, 90.28, 0.923), "cnn": (69_633, 0.418, 78.23, 0.942),
            "tcn": (133_953, 1.613, 35.31, 0.988),
            "transformer": (104_129, 0.754, 30.82, 0.991),
            "lstm": (60_545, 0.371, 26.99, 0.992)}
PAPER_T2 = {0.10: (5, 43.22, 28.71, 0.9763), 0.15: (8, 50.23, 33.95, 0.9702),
            0.30: (16, 41.93, 25.35, 0.9804), 0.50: (28, 35.53, 21.21, 0.9821),
            1.00: (56, 26.99, 14.64, 0.9922)}
PAPER_T3 = {"full": 26.99, "no_velocity": 30.40, "no_torque": 26.39, "no_ft": 65.63}
LABELS_T3 = {"full": "Baseline (full state)", "no_velocity": "No velocity",
             "no_torque": "No joint torque", "no_ft": "No F/T sensor"}

HEADER = ("> **Simulated data.** Every number below was measured on the tipforce simulator's "
          "benchmark, not on the paper's robot; the paper's column is its real-data result, "
          "for comparison only.")


def _ms(d: dict[str, Any], key: str, digits: int = 2) -> str:
    v = d[key]
    if d.get("n_seeds", 2) < 2:
        return f"{v['mean']:.{digits}f}"  # one seed: no spread to show
    return f"{v['mean']:.{digits}f} ± {v['std']:.{digits}f}"


def _opt(d: dict[str, Any], key: str, digits: int = 3) -> str:
    """Like ``_ms`` for a score older runs did not record (shown as –)."""
    return _ms(d, key, digits) if key in d else "–"


def _table1(doc: dict[str, Any]) -> list[str]:
    rows = doc["rows"]
    lines = ["| Model | Params | History (samples) | Latency eager / ORT (ms) | RMSE (ADC) | "
             "nRMSE | RMSE (N) | R² | paper: params / ms / RMSE / R² |",
             "|---|---|---|---|---|---|---|---|---|"]
    for arch, r in rows.items():
        p = PAPER_T1.get(arch)
        hist = "whole trial (stream)" if r["field"] is None else str(r["field"])
        lines.append(
            f"| {r['label']} | {r['params']:,} | {hist} | {r['latency_ms']:.3f} / "
            f"{r['latency_ort_ms']:.3f} | {_ms(r, 'rmse')} | {_opt(r, 'nrmse')} | "
            f"{_ms(r, 'rmse_n', 3)} | "
            f"{_ms(r, 'r2', 4)} | "
            + (f"{p[0]:,} / {p[1]} / {p[2]} / {p[3]} |" if p else "– |"))
        if "windows" in r:
            w = r["windows"]
            lines.append(f"| LSTM, fresh windows T={doc['stream_vs_windows']['T']} | "
                         f"{r['params']:,} | {doc['stream_vs_windows']['T']} | – | "
                         f"{_ms(w, 'rmse')} | {_opt(w, 'nrmse')} | {_ms(w, 'rmse_n', 3)} | "
                         f"{_ms(w, 'r2', 4)} | – |")
    wx = doc["wilcoxon"]
    lines += ["", f"Ranking by mean RMSE: {' < '.join(doc['ranking'])}. Wilcoxon signed-rank, "
              f"{wx['best']} vs {wx['runner_up']} over {wx['n_trials']} validation trials "
              f"(per-trial RMSE averaged over seeds): p = {wx['p']:.3g} "
              "(paper: LSTM vs Transformer, p = 0.049)."]
    if "stream_vs_windows" in doc:
        sw = doc["stream_vs_windows"]
        lines += ["", f"LSTM as a stream (h/c carried through each whole trial): RMSE "
                  f"{sw['stream_rmse']['mean']:.2f} ADC; the same models on fresh windows of "
                  f"T = {sw['T']}: {sw['windows_rmse']['mean']:.2f} ADC (Wilcoxon p = "
                  f"{sw['p']:.3g})."]
        lstm = rows["lstm"]
        if "stream_step_ms" in lstm:
            lines.append(f"LSTM stream step (B = 1, eager, one thread): "
                         f"{lstm['stream_step_ms']:.3f} ms.")
    src = sorted({s for r in rows.values() for run in r["runs"] for s in run["newton_source"]})
    lines += ["", f"Newtons: {', '.join(src)}. Latency: single thread, batch 1, one window of "
              "T samples (p50)."]
    return lines


def _table2(doc: dict[str, Any]) -> list[str]:
    lines = ["| Data fraction | Trials | RMSE (ADC) | nRMSE | RMSE (N) | MAE (ADC) | R² | paper: "
             "trials / RMSE / MAE / R² |", "|---|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        p = PAPER_T2.get(round(r["fraction"], 2))
        lines.append(f"| {r['fraction']:.0%} | {r['trials']} | {_ms(r, 'rmse')} | "
                     f"{_opt(r, 'nrmse')} | {_ms(r, 'rmse_n', 3)} | {_ms(r, 'mae')} | "
                     f"{_ms(r, 'r2', 4)} | "
                     + (f"{p[0]} / {p[1]} / {p[2]} / {p[3]} |" if p else "– |"))
    return [*lines, "", _newton_note(doc)]


def _table3(doc: dict[str, Any]) -> list[str]:
    lines = ["| Configuration | Input dim | RMSE (ADC) | nRMSE | RMSE (N) | Wilcoxon p vs full | "
             "paper RMSE |", "|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        p = r.get("p_vs_full")
        lines.append(f"| {LABELS_T3.get(r['config'], r['config'])} | {r['input_dim']} | "
                     f"{_ms(r, 'rmse')} | {_opt(r, 'nrmse')} | {_ms(r, 'rmse_n', 3)} | "
                     f"{'–' if p is None else f'{p:.3g}'} | {PAPER_T3.get(r['config'], '–')} |")
    return [*lines, "", _newton_note(doc)]


def _newton_note(doc: dict[str, Any]) -> str:
    """Say how ADC counts became newtons (the trials' calibration or the nominal 120/N)."""
    sources = sorted({s for r in doc["rows"] for run in r.get("runs", [])
                      for s in run.get("newton_source", [])})
    return f"Newtons: {', '.join(sources) or 'not recorded'}."


def _table_window(doc: dict[str, Any]) -> list[str]:
    lines = ["| T (samples) | T (s) | RMSE (ADC), fresh windows | nRMSE | R² |",
             "|---|---|---|---|---|"]
    for r in doc["rows"]:
        lines.append(f"| {r['T']} | {r['seconds']:.2f} | {_ms(r, 'rmse')} | {_opt(r, 'nrmse')} | "
                     f"{_ms(r, 'r2', 4)} |")
    s = doc["stream"]
    lines.append(f"| stream (∞) | whole trial | {_ms(s, 'rmse')} | {_opt(s, 'nrmse')} | "
                 f"{_ms(s, 'r2', 4)} |")
    return lines


def protocol_line(doc: dict[str, Any]) -> str:
    """Name the benchmark protocol a table's dataset was made with (protocols.toml)."""
    proto = (doc.get("dataset_info") or {}).get("protocol")
    if isinstance(proto, dict):
        return (f"Protocol: `{proto.get('name')}` (`{proto.get('file')}`, sha256 "
                f"`{str(proto.get('file_sha256'))[:12]}`): {proto.get('description')}.")
    return ("Protocol: `varied` (the dataset predates `physics/data/protocols.toml`: every "
            "trial redraws its motion plan, F/T not tared).")


def _provenance(doc: dict[str, Any]) -> list[str]:
    """Name the protocol (physics/data/protocols.toml) and the recipe (trainer.py) used."""
    train = doc.get("config", {}).get("train", {})
    keys = ("formulation", "T", "labels_per_window", "lr", "window_batch", "windows_per_epoch",
            "max_epochs", "patience", "lr_patience", "inner_val_fraction", "max_minutes",
            "budget_clock")
    recipe = ", ".join(f"{k}={train[k]}" for k in keys if k in train)
    return [protocol_line(doc),
            f"Recipe: `training/trainer.py` `TrainConfig` — {recipe or 'not recorded'}."]


TITLES = {"1": "Table I: temporal architectures (baseline wood × standard)",
          "2": "Table II: training data volume (LSTM)",
          "3": "Table III: input modality ablation (LSTM)",
          "window": "Beyond the paper: RMSE against history length T (LSTM)"}
BODIES = {"1": _table1, "2": _table2, "3": _table3, "window": _table_window}


def write_markdown(doc: dict[str, Any], path: Path) -> Path:
    """Write the Markdown report of one table."""
    t = doc["table"]
    cfg = doc["config"]
    lines = [f"# {TITLES[t]}", "", HEADER, "",
             f"Command: `{doc['command']}`" if doc.get("command") else "", "",
             f"Data: `{doc['data']}` (manifest digest `{doc['data_digest'][:12]}`), "
             f"{cfg['seeds']} seed(s), {'quick' if cfg['quick'] else 'full'} run, "
             f"{doc['wall_seconds'] / 60:.1f} min. Values: mean ± std over seeds, "
             "pooled over the validation trials, which training never saw (early stopping "
             "and the learning-rate schedule use an inner split of the training trials). "
             "nRMSE = RMSE / std of the labels scored.", "", *_provenance(doc), "",
             *BODIES[t](doc), ""]
    path.write_text("\n".join(lines))
    return path
