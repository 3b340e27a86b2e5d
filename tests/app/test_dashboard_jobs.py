"""The dashboard's jobs table: before and after computed the same way on the same trials,
and labelled so; a rejection's reason in full (issue 31), swab and rig.
"""

from __future__ import annotations

import html
import re

import pytest

from tests.app.served import (
    Served,
    served_app,  # noqa: F401  (the fixture `served`)
)
from tests.app.test_version_policy import OTHER, _upload


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_a_rejected_job_shows_cv_figures_and_its_whole_reason(served: Served,
                                                              model: str) -> None:
    served.app.state.services.settings.adapt_margin = 0.99
    assert _upload(served, model, OTHER[model], range(50, 53)) == "rejected"
    (job,) = [
        j for j in _jobs(served) if j["state"] == "rejected"]
    page = served.client.get("/dashboard", params={"model": model}).text
    row = re.search(r'<tr data-testid="job" data-state="rejected">(.*?)</tr>', page, re.S)
    assert row is not None
    cells = html.unescape(re.sub(r"<[^>]+>", "", row.group(1)))
    val, mode = job["validation"], job["fit_mode"]
    assert f"{val['z0']:.1f} → {val[mode]:.1f} cv ({mode})" in " ".join(cells.split())
    assert job["cv_rmse_before"] == val["z0"]
    assert job["cv_rmse_after"] == val[mode]
    assert " ".join(job["reason"].split()) in " ".join(cells.split())  # not cut short
    assert "in-sample" in page
    assert "leave one trial out" in page


def _jobs(s: Served) -> list[dict[str, object]]:
    from registry.services import Registry

    registry: Registry = s.app.state.services.registry
    return [s.client.get(f"/adaptations/{j.id}").json() for j in registry.list_jobs(limit=10)]
