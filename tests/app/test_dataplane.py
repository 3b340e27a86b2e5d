"""One data plane, built once, is what REST, gRPC and the stream opener resolve through."""

from __future__ import annotations

from typing import Any

import pytest

from app.serving.dataplane import DataPlane
from tests.app.served import (
    Served,
    grpc,
    rest,
    served_app,  # noqa: F401  (the fixture `served`)
    stream,
    windows,
)


@pytest.mark.parametrize("model", ["tiny", "rig"])
def test_rest_grpc_and_streams_resolve_through_the_one_data_plane(
        served: Served, model: str, monkeypatch: pytest.MonkeyPatch) -> None:
    plane = served.app.state.services.dataplane
    assert isinstance(plane, DataPlane)
    assert served.app.state.streams.plane is plane
    assert served.app.state.grpc.plane is plane
    seen: list[str] = []
    resolve = plane.resolve

    def counted(name: str, ref: str | None, choice: Any, **kwargs: Any) -> Any:
        seen.append(name)
        return resolve(name, ref, choice, **kwargs)

    monkeypatch.setattr(plane, "resolve", counted)
    x = windows(model)
    assert rest(served, model, x).status_code == 200
    grpc(served, model, x)
    stream(served, model, x[0])
    assert seen == [model, model, model]
