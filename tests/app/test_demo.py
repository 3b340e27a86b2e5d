"""The demo's table: fits 80 columns whole, and its JSON has the promised shape."""

from __future__ import annotations

import json
from pathlib import Path

from rich.console import Console

from app.demo import RegimeRow, summary, table, write_json
from physics.trial import BASELINE, SURFACES, TOOLS


def rows() -> list[RegimeRow]:
    out = []
    for i, (s, t) in enumerate((s, t) for s in SURFACES for t in TOOLS if (s, t) != BASELINE):
        accepted = i % 3 != 0
        out.append(RegimeRow(surface=s, tool=t, decision="accepted" if accepted else "rejected",
                             test_rmse_z0=1234.5 - i, test_rmse_adapted=(1000.0 + i if accepted
                                                                         else 1234.5 - i),
                             mode="z+readout" if i % 2 else "z", cv_z0=999.9, cv_fit=None
                             if i == 4 else 888.8))
    return out


def test_the_table_fits_80_columns_without_cutting_a_cell() -> None:
    console = Console(width=80, record=True, color_system=None)
    console.print(table(rows()))
    text = console.export_text()
    assert max(len(line) for line in text.splitlines()) <= 80
    assert "…" not in text
    for r in rows():
        assert f"{r.surface}×{r.tool}" in text
    assert "z+readout" in text
    assert "rejected" in text
    assert "accepted" in text
    assert "1234.5" in text


def test_json_lists_each_regime_with_its_decision(tmp_path: Path) -> None:
    path = tmp_path / "out" / "demo.json"
    write_json(rows(), path)
    doc = json.loads(path.read_text())
    assert len(doc) == 8
    assert set(doc[0]) == {"surface", "tool", "decision", "test_rmse_z0", "test_rmse_adapted"}
    assert {d["decision"] for d in doc} == {"accepted", "rejected"}
    assert doc[1]["test_rmse_adapted"] == 1001.0


def test_summary_counts_wins_and_accepted_losses() -> None:
    rs = rows()
    line = summary(rs)
    wins = sum(r.test_rmse_adapted < r.test_rmse_z0 for r in rs)
    assert f"in {wins} of 8 regimes" in line
    assert "simulated" in line


def test_a_port_in_use_is_refused_before_the_set_up(tmp_path: Path) -> None:
    import socket

    from typer.testing import CliRunner

    from app import cli as root

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = CliRunner().invoke(root.build(), [
            "demo", "--no-serve", "--port", str(port), "--grpc-port", "0",
            "--data-dir", str(tmp_path)])
    assert result.exit_code == 2, result.output
    assert f"port {port} on 127.0.0.1 is in use" in result.output
    assert not (tmp_path / "demo").exists()  # nothing simulated, trained or registered
