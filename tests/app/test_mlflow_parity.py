"""MLflow parity over REST, swab and rig (issue 31): tags on versions and contexts, and
deleting a version with its contexts, refused while an alias points at it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.app.conftest import BACKENDS
from tests.app.rig import upload_version
from tests.app.served import (
    Served,
    rest,
    served_app,  # noqa: F401  (the fixture `served`)
    windows,
)


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_tags_on_versions_and_contexts(served: Served, model: str) -> None:
    c = served.client
    r = c.put(f"/models/{model}/versions/1/tags/validated_by", headers=served.writer,
              json={"value": "ann"})
    assert r.status_code == 200, r.text
    assert r.json() == {"tags": {"validated_by": "ann"}}
    assert c.put(f"/models/{model}/versions/1/tags/k", headers=served.reader,
                 json={"value": "v"}).status_code == 403
    assert c.get(f"/models/{model}@1").json()["tags"] == {"validated_by": "ann"}
    assert c.get(f"/v2/models/{model}").json()["parameters"]["tags"] == {"validated_by": "ann"}
    assert c.delete(f"/models/{model}/versions/1/tags/validated_by",
                    headers=served.writer).json() == {"tags": {}}
    assert c.delete(f"/models/{model}/versions/1/tags/validated_by",
                    headers=served.writer).status_code == 404
    cid = served.contexts[model]
    r = c.put(f"/contexts/{cid}/tags/ticket", headers=served.writer, json={"value": "T-7"})
    assert r.json()["tags"] == {"ticket": "T-7"}
    assert c.get(f"/contexts/{cid}").json()["tags"] == {"ticket": "T-7"}
    assert c.put(f"/contexts/{cid}/tags/bad%0Akey", headers=served.writer,
                 json={"value": ""}).status_code == 422
    assert c.delete(f"/contexts/{cid}/tags/ticket", headers=served.writer).json()["tags"] == {}


@pytest.mark.parametrize("database", BACKENDS, indirect=True)
@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_delete_a_version_with_its_contexts(served: Served, model: str, backbone_dir: Path,
                                            rig_backbone_dir: Path) -> None:
    c = served.client
    upload_version(c, served.admin, backbone_dir if model == "tiny" else rig_backbone_dir,
                   name=model, alias="staging")
    r = c.delete(f"/models/{model}/versions/1", headers=served.admin)
    assert r.status_code == 409  # production points at it
    assert r.json()["error"]["details"]["aliases"] == ["production"]
    assert c.delete(f"/models/{model}/versions/2", headers=served.writer).status_code == 403
    r = c.delete(f"/models/{model}/versions/2", headers=served.admin)
    assert r.status_code == 409  # staging
    assert c.delete(f"/models/{model}/aliases/staging", headers=served.admin).status_code == 200
    r = c.delete(f"/models/{model}/versions/2", headers=served.admin)
    assert r.status_code == 200, r.text
    assert (r.json()["version"], r.json()["contexts"]) == (2, 0)
    assert c.get(f"/models/{model}@2").status_code == 404
    assert rest(served, model, windows(model), version="2").status_code == 404
    # Version 1 with its context: move production away (forced), then delete it.
    upload_version(c, served.admin, backbone_dir if model == "tiny" else rig_backbone_dir,
                   name=model, alias="next")
    assert c.get(f"/models/{model}/versions").json()[-1]["version"] == 3  # 2 not reused
    assert c.put(f"/models/{model}/aliases/production", headers=served.admin,
                 json={"version": 3, "force": True}).status_code == 200
    r = c.delete(f"/models/{model}/versions/1", headers=served.admin)
    assert r.status_code == 200, r.text
    assert r.json()["contexts"] == 1
    assert c.get(f"/contexts/{served.contexts[model]}").status_code == 404
    history = c.get(f"/models/{model}/aliases", params={"alias": "production"}).json()
    assert [h["to_version"] for h in history] == [1, 3]  # the history outlives version 1
    assert rest(served, model, windows(model)).json()["model_version"] == "3"
