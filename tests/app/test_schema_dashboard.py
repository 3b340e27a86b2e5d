"""The dashboard's context bank for versions of other signal schemas, over HTTP.

Two context labels: a matrix of label₁ values × label₂ values (the swab's 3×3 is
test_dashboard.py's); one label, or more than two: a list keyed by the label values. The
baseline regime (the version's base context) is marked either way.
"""

from __future__ import annotations

import re
from pathlib import Path

from registry.artifacts import LocalArtifactStore
from signals import Channel, SignalSchema
from tests.app.conftest import Env
from tests.registry.factories import RIG, add_context, register_bundle, write_bundle

THREE = SignalSchema(
    name="three-labels", channels=(Channel("a", "1"), Channel("b", "1")),
    label=Channel("y", "mN·m"), sample_rate_hz=50.0,
    context_labels=("instrument", "jaw", "condition"))


def _register(env: Env, tmp_path: Path, schema: SignalSchema, base: dict[str, str],
              name: str) -> object:
    store = LocalArtifactStore(env.settings.registry.artifacts_dir)
    root = write_bundle(tmp_path / name, schema=schema, base_context=base, seed=name)
    return register_bundle(env.db, store, root, name=name)


def test_two_labels_draw_a_matrix_with_the_baseline_marked(env: Env, tmp_path: Path) -> None:
    base = {"instrument": "Tool_A", "condition": "Base"}
    version = _register(env, tmp_path, RIG, base, "rig")
    add_context(env.db, version, {"instrument": "Tool_A", "condition": "Pitch_2"})  # type: ignore[arg-type]
    add_context(env.db, version, {"instrument": "Tool_B", "condition": "Base"})  # type: ignore[arg-type]
    r = env.client.get("/dashboard", params={"model": "rig"})
    assert r.status_code == 200, r.text
    html = r.text
    assert 'data-testid="bank-matrix"' in html
    assert 'data-labels="instrument,condition"' in html
    assert "Rows: instrument · columns: condition" in html
    header = re.search(r"<thead><tr><th></th>(.*?)</tr></thead>", html)
    assert header is not None
    assert re.findall(r"<th>([^<]+)</th>", header.group(1)) == ["Base", "Pitch_2"]
    assert len(re.findall(r'data-testid="cell"', html)) == 2
    assert re.search(r'data-testid="baseline-cell" data-instrument="Tool_A" '
                     r'data-condition="Base" data-baseline="true"', html)
    assert re.search(r'data-testid="cell" data-instrument="Tool_B" data-condition="Base"', html)
    assert html.count('<td class="cell empty" data-instrument="Tool_B" '
                      'data-condition="Pitch_2">') == 1
    assert "surface" not in html.split('id="models"')[0]  # the bank names no swab labels


def test_three_labels_draw_a_list_keyed_by_the_label_values(env: Env, tmp_path: Path) -> None:
    base = {"instrument": "Tool_4", "jaw": "L", "condition": "4"}
    version = _register(env, tmp_path, THREE, base, "three")
    for condition in ("Pitch_2", "Roll_1"):
        add_context(env.db, version, {"instrument": "Tool_4", "jaw": "L",  # type: ignore[arg-type]
                                      "condition": condition})
    add_context(env.db, version, base)  # type: ignore[arg-type]
    html = env.client.get("/dashboard", params={"model": "three"}).text
    assert 'data-testid="bank-list"' in html
    assert 'data-testid="bank-matrix"' not in html
    rows = re.findall(r'<tr data-testid="bank-row">(.*?)</tr>', html, re.S)
    values = [re.findall(r"<th>([^<]+)</th>", row) for row in rows]
    assert values == [["Tool_4", "L", "4"], ["Tool_4", "L", "Pitch_2"],
                      ["Tool_4", "L", "Roll_1"]]  # the baseline first, then by values
    assert 'data-baseline="true"' in rows[0]
    assert "· baseline" in rows[0]
    assert all('data-baseline' not in row for row in rows[1:])
    assert 'data-context-key="instrument=Tool_4,jaw=L,condition=Roll_1"' in rows[2]
    page = env.client.get(re.findall(r'href="(/dashboard/contexts/\d+)"', rows[2])[0])
    assert page.status_code == 200
    assert "Tool_4 × L × Roll_1" in page.text


def test_one_label_lists_its_values_and_the_swab_keeps_its_matrix(env: Env,
                                                                  tmp_path: Path) -> None:
    one = SignalSchema(name="one-label", channels=(Channel("a", "1"),), label=Channel("y", "N"),
                       sample_rate_hz=10.0, context_labels=("rig",))
    version = _register(env, tmp_path, one, {"rig": "R1"}, "one")
    add_context(env.db, version, {"rig": "R2"})  # type: ignore[arg-type]
    html = env.client.get("/dashboard", params={"model": "one"}).text
    rows = re.findall(r'<tr data-testid="bank-row">(.*?)</tr>', html, re.S)
    assert [re.findall(r"<th>([^<]+)</th>", r) for r in rows] == [["R1"], ["R2"]]
    assert 'data-testid="baseline-cell" data-rig="R1"' in rows[0]
    swab = env.client.get("/dashboard", params={"model": "tiny"}).text
    assert "Rows: surface · columns: tool" in swab
    assert re.findall(r'data-testid="baseline-cell"[^>]*>', swab) == [
        'data-testid="baseline-cell" data-surface="wood" data-tool="standard" '
        'data-baseline="true">']
