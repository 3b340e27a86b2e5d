"""Numbers from clients parsed strictly (issue 33, item 5): ASCII digits within a range on
every front end, a typed 4xx / gRPC status for a bad one, no traceback to the client and
nothing at ERROR level for a client's mistake."""

from __future__ import annotations

import json
import logging

import grpc as grpclib
import pytest
import tritonclient.grpc as grpcclient
from tritonclient.grpc import service_pb2 as pb
from tritonclient.grpc import service_pb2_grpc as pb_grpc
from tritonclient.utils import InferenceServerException
from websockets.sync.client import connect

from app.serving.numbers import parse_count, parse_id
from client.stream import stream_url
from registry.errors import InvalidError
from tests.app.served import (
    Served,
    body,
    served_app,  # noqa: F401  (the fixture `served`)
    windows,
)

URL = "/v2/models/tiny/infer"
HEADER = "Inference-Header-Content-Length"
ODD_DIGITS = ["²", "٣", "３", "1_0", " 12 3", "-1", "+3", "0x10", "1e3", ""]


@pytest.mark.parametrize("text", ODD_DIGITS)
def test_parse_count_takes_ascii_digits_only(text: str) -> None:
    with pytest.raises(InvalidError, match="ASCII digits"):
        parse_count(text, what="n", maximum=10**6)


@pytest.mark.parametrize("value", ["²", "٣", "0", 0, -1, 2**31, 10**30, True, 1.5, None,
                                   "9" * 400])
def test_parse_id_refuses_what_names_no_id(value: object) -> None:
    with pytest.raises(InvalidError):
        parse_id(value, what="context_id")


def test_parse_id_takes_ints_and_digit_strings() -> None:
    assert parse_id(3, what="x") == parse_id("3", what="x") == 3
    assert parse_count(" 12 ", what="n", maximum=12) == 12


def _no_client_errors_logged(caplog: pytest.LogCaptureFixture) -> None:
    bad = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert not bad, [r.getMessage()[:200] for r in bad]


@pytest.mark.parametrize("value", [b"\xb2", "٣".encode(), b"-1", b"1e3",
                                   b"9" * 23])
def test_header_length_of_odd_digits_is_a_400(served: Served, value: bytes,
                                              caplog: pytest.LogCaptureFixture) -> None:
    raw = json.dumps(body(windows("tiny", 1))).encode()
    caplog.set_level(logging.INFO)
    r = served.client.post(URL, content=raw, headers={HEADER: value,
                                                      "Content-Type": "application/json"})
    assert r.status_code == 400, r.text
    assert HEADER in r.json()["error"]
    assert "Traceback" not in r.text
    _no_client_errors_logged(caplog)


@pytest.mark.parametrize("cid", ["²", "٣", "３", 10**30, "1" * 30, -3, 0, 1.0, True])
def test_rest_context_id_of_odd_digits_is_a_400(served: Served, cid: object,
                                                caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    r = served.client.post(URL, json=body(windows("tiny", 1), context_id=cid))
    assert r.status_code == 400, r.text
    assert "context_id" in r.json()["error"]
    _no_client_errors_logged(caplog)


@pytest.mark.parametrize("ref", ["²", "٣"])
def test_rest_version_of_odd_digits_names_no_version(served: Served, ref: str) -> None:
    r = served.client.post(f"/v2/models/tiny/versions/{ref}/infer",
                           json=body(windows("tiny", 1)))
    assert r.status_code == 404, r.text  # an alias by that name: none, not version 3 / a 500


@pytest.mark.parametrize("cid", ["²", "٣", "-1"])
def test_grpc_context_id_of_odd_digits_is_invalid_argument(served: Served, cid: str) -> None:
    x = windows("tiny", 1)
    with grpcclient.InferenceServerClient(served.grpc) as c:
        inp = grpcclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)
        with pytest.raises(InferenceServerException) as err:
            c.infer("tiny", [inp], parameters={"context_id": cid})
    assert err.value.status() == "StatusCode.INVALID_ARGUMENT"
    assert "context_id" in err.value.message()
    assert "invalid literal" not in err.value.message()  # no Python exception text


def test_grpc_unexpected_errors_answer_internal_without_their_text(
        served: Served, monkeypatch: pytest.MonkeyPatch) -> None:
    from app.serving import oip

    def boom(parameters: object) -> None:
        raise ValueError("secret internals /etc/passwd")

    monkeypatch.setattr(oip, "choose_context", boom)
    x = windows("tiny", 1)
    with grpcclient.InferenceServerClient(served.grpc) as c:
        inp = grpcclient.InferInput("window", list(x.shape), "FP32")
        inp.set_data_from_numpy(x)
        with pytest.raises(InferenceServerException) as err:
            c.infer("tiny", [inp])
    assert err.value.status() == "StatusCode.INTERNAL"
    assert "secret" not in err.value.message()


def test_grpc_unimplemented_methods_log_no_error(served: Served,
                                                 caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    with grpclib.insecure_channel(served.grpc) as channel:
        stub = pb_grpc.GRPCInferenceServiceStub(channel)
        for _ in range(20):
            with pytest.raises(grpclib.RpcError) as err:
                stub.RepositoryModelLoad(pb.RepositoryModelLoadRequest(model_name="x"))
            assert err.value.code() == grpclib.StatusCode.UNIMPLEMENTED
    _no_client_errors_logged(caplog)
    assert not [r for r in caplog.records if r.exc_info]


@pytest.mark.parametrize("cid", [10**30, 2**31, 0, -1, "²", "٣"])
def test_stream_context_id_out_of_range_is_a_frame_error(served: Served, cid: object,
                                                         caplog: pytest.LogCaptureFixture
                                                         ) -> None:
    caplog.set_level(logging.INFO)
    with connect(stream_url(served.url, "tiny")) as ws:
        ws.send(json.dumps({"type": "open", "context_id": cid}))
        answer = json.loads(ws.recv(timeout=10))
        assert answer["type"] == "error", answer
        assert answer["code"] == "bad_open"
        assert "context_id" in answer["message"]
        # The socket is still open: a good open after the bad one is served.
        ws.send(json.dumps({"type": "open"}))
        assert json.loads(ws.recv(timeout=10))["type"] == "opened"
    _no_client_errors_logged(caplog)


def test_rest_unexpected_errors_answer_json_without_their_text(
        served: Served, monkeypatch: pytest.MonkeyPatch) -> None:
    from app.serving import oip

    def boom(parameters: object) -> None:
        raise ValueError("secret internals /etc/passwd")

    monkeypatch.setattr(oip, "choose_context", boom)
    r = served.client.post(URL, json=body(windows("tiny", 1)))
    assert r.status_code == 500
    assert r.json() == {"error": "internal error; see the server log"}
    assert "secret" not in r.text
