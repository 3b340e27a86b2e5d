"""Markdown for the real-data tables (Table I and Table IV on recorded data)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

HEADER = ("> **Real recordings.** Every number below was measured in this run on recorded "
          "laboratory data ({source}), not on the simulator; figures from the literature are "
          "marked as such and were not computed here.")


def _ms(d: dict[str, Any], key: str, digits: int = 2) -> str:
    v = d[key]
    if d.get("n_seeds", 2) < 2:
        return f"{v['mean']:.{digits}f}"
    return f"{v['mean']:.{digits}f} ± {v['std']:.{digits}f}"


def _source(doc: dict[str, Any]) -> str:
    schema = doc["schema"]
    return f"schema `{schema['name']}`: {schema.get('description', '')}".rstrip(": ")


def _context(doc: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v}" for k, v in doc["context"].items())


def write_table1(doc: dict[str, Any], path: Path) -> Path:
    """Write the real-data Table I report."""
    unit, schema = doc["unit"], doc["schema"]
    rate = schema["sample_rate_hz"]
    tcfg = doc["config"]["train"]
    lines = ["# Table I on real recordings", "", HEADER.format(source=_source(doc)), "",
             f"Base condition: {_context(doc)} — {doc['n_train']} training trials, "
             f"{doc['n_val']} held-out trials (split by trial, stratified over the speed × load "
             f"grid). Inputs: {', '.join(c['name'] for c in schema['channels'])} at "
             f"{rate:g} Hz; label: {schema['label']['name']} [{unit}]. "
             f"{doc['config']['seeds']} seeds per row (mean ± std over seeds).", "",
             f"Command: `{doc['command']}`", "",
             f"| Model | Params | History | Latency eager / ORT (ms) | RMSE ({unit}) | nRMSE | "
             "R² | train s (per run) |", "|---|---|---|---|---|---|---|---|"]
    for arch, r in doc["rows"].items():
        hist = ("whole trial (stream)" if arch == "lstm"
                else f"{tcfg['T']} samples ({tcfg['T'] / rate:g} s)")
        lines.append(f"| {r['label']} | {r['params']:,} | {hist} | {r['latency_ms']:.3f} / "
                     f"{r['latency_ort_ms']:.3f} | {_ms(r, 'rmse')} | {_ms(r, 'nrmse', 3)} | "
                     f"{_ms(r, 'r2', 4)} | {r['train_seconds']['train_seconds']['mean']:.0f} |")
    for lin in doc["linear"]:
        lines.append(f"| Linear least squares, {lin['lags']} lag(s) | {lin['params']:,} | "
                     f"{lin['lags']} samples ({lin['history_s']:g} s) | – | {lin['rmse']:.2f} | "
                     f"{lin['nrmse']:.3f} | {lin['r2']:.4f} | – |")
    pub = doc.get("published")
    if pub:
        lines.append(f"| Published: {pub[0]} | – | – | – | {pub[1]:.2f} (literature) | – | – "
                     "| – |")
    wx = doc["wilcoxon"]
    lines += ["", f"Ranking by mean RMSE: {' < '.join(doc['ranking'])}. Wilcoxon signed-rank, "
              f"{wx['best']} vs {wx['runner_up']} over {wx['n_trials']} held-out trials "
              f"(per-trial RMSE averaged over seeds): p = {wx['p']:.3g}."]
    if "lstm" in doc["rows"]:
        lstm = doc["rows"]["lstm"]
        best_lin = min(doc["linear"], key=lambda r: r["rmse"]) if doc["linear"] else None
        if best_lin:
            ratio = lstm["rmse"]["mean"] / best_lin["rmse"]
            lines.append(f"LSTM (the FiLM backbone at z₀: FiLM is grafted as the identity) "
                         f"{lstm['rmse']['mean']:.2f} {unit} = {ratio:.2f} × the best linear "
                         f"model ({best_lin['lags']} lags, {best_lin['rmse']:.2f} {unit}).")
        if "stream_step_ms" in lstm:
            lines.append(f"LSTM stream step (B = 1, eager, one thread): "
                         f"{lstm['stream_step_ms']:.3f} ms.")
        lines.append(f"Training time (benchmark figure, this 2-core machine, "
                     f"{doc['config']['jobs']} run(s) at once, one thread each): LSTM "
                     f"{lstm['train_seconds']['train_seconds']['mean'] / 60:.1f} min per run.")
    if doc["ablations"]:
        ab = doc["config"].get("ablation_seeds") or doc["config"]["seeds"]
        lines += ["", "## Input ablation (LSTM)", "", f"{ab} seeds per ablation row.", "",
                  f"| Inputs | Channels | RMSE ({unit}) | nRMSE | R² | p vs all inputs |",
                  "|---|---|---|---|---|---|"]
        if "lstm" in doc["rows"]:
            r = doc["rows"]["lstm"]
            lines.append(f"| all inputs | {', '.join(c['name'] for c in schema['channels'])} | "
                         f"{_ms(r, 'rmse')} | {_ms(r, 'nrmse', 3)} | {_ms(r, 'r2', 4)} | – |")
        for a in doc["ablations"]:
            lines.append(f"| {a['config']} | {', '.join(a['channels'])} | {_ms(a, 'rmse')} | "
                         f"{_ms(a, 'nrmse', 3)} | {_ms(a, 'r2', 4)} | "
                         f"{a.get('p_vs_full', float('nan')):.3g} |")
    lines += ["", "Latency: single thread, batch 1, one window of T samples (p50). nRMSE: RMSE "
              "over the standard deviation of the held-out labels.", "",
              "![a held-out trial under each estimator](val_trial.png)", ""]
    path.write_text("\n".join(lines) + "\n")
    return path
