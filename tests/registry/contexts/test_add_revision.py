"""Recording a revision: checked z and digests, the context created once, revived, logged."""

from __future__ import annotations

import logging

import pytest

from registry.contexts.entities import NewRevision
from registry.contexts.service import add_revision, get_context_by_id, retire_context
from registry.db import Database
from registry.errors import InvalidError, NotFoundError
from registry.models.entities import ModelVersion

from ..factories import add_context, digest_of, make_context
from .revisions import DIGESTS


@pytest.mark.parametrize("z", [(1.0, 2.0), (1.0, 2.0, 3.0, 4.0, 5.0)])
def test_a_z_of_the_wrong_length_is_invalid_naming_both_lengths(
        db: Database, version: ModelVersion, z: tuple[float, ...]) -> None:
    with pytest.raises(InvalidError) as err:
        make_context(db, version, z=z)
    assert err.value.details == {"got": len(z), "expected": 4}
    assert f"z has {len(z)} values but the model version expects d_z=4" in str(err.value)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_a_z_with_one_value_not_finite_is_invalid(db: Database, version: ModelVersion,
                                                   bad: float) -> None:
    with pytest.raises(InvalidError, match=r"^z contains NaN or infinite values; refusing"):
        make_context(db, version, z=(1.0, bad, 3.0, 4.0))
    with db.read() as s, pytest.raises(NotFoundError):
        get_context_by_id(session=s, context_id=1)


def test_a_support_digest_that_is_not_a_sha256_is_invalid(db: Database,
                                                          version: ModelVersion) -> None:
    with pytest.raises(InvalidError) as err:
        make_context(db, version, support_digests=(digest_of("ok"), "ABC"))
    assert err.value.details["field"] == "support trial digest"
    assert err.value.details["value"] == "ABC"


def test_labels_the_versions_schema_does_not_name_are_invalid(db: Database,
                                                              rig: ModelVersion) -> None:
    with pytest.raises(InvalidError) as err:
        add_context(db, rig, {"instrument": "T1", "jaw": "L"})
    assert str(err.value).startswith(f"context of {rig.ref}: missing label(s) ['condition']")
    assert err.value.details["extra"] == ["jaw"]


def test_an_unknown_version_is_not_found(db: Database) -> None:
    with db.write() as s, pytest.raises(NotFoundError) as err:
        add_revision(session=s, model_version_id=42, surface="steel", tool="soft",
                     new=NewRevision(z=(0.0,) * 4), created_by="ann")
    assert err.value.details == {"model_version_id": 42}


def test_a_context_must_be_named(db: Database, version: ModelVersion) -> None:
    with db.write() as s, pytest.raises(InvalidError, match="name the context"):
        add_revision(session=s, model_version_id=version.id, new=NewRevision(z=(0.0,) * 4),
                     created_by="ann")


def test_the_first_revision_creates_the_context_and_later_ones_keep_it(
        db: Database, version: ModelVersion) -> None:
    first = make_context(db, version, support_digests=DIGESTS)
    with db.write() as s:
        second = add_revision(session=s, model_version_id=version.id, surface="steel",
                              tool="soft", new=NewRevision(z=(2.0,) * 4, source="imported"),
                              created_by="bob")
    assert first.current.support_digests == DIGESTS
    assert (first.labels, first.context_key) == ({"surface": "steel", "tool": "soft"},
                                                 "surface=steel,tool=soft")
    assert (second.id, second.created_by, second.created_at) == (
        first.id, "tester", first.created_at)
    assert (second.current_revision, second.current.revision) == (2, 2)
    assert (second.current.source, second.current.created_by) == ("imported", "bob")
    assert second.current.created_at >= first.current.created_at
    assert second.current.note == ""
    assert second.current.support_digests == ()


def test_contexts_of_a_version_are_keyed_by_their_labels(db: Database,
                                                         rig: ModelVersion) -> None:
    one = add_context(db, rig, {"condition": "A", "instrument": "T1"})
    two = add_context(db, rig, {"instrument": "T1", "condition": "B"})
    again = add_context(db, rig, {"instrument": "T1", "condition": "A"})
    assert one.id == again.id != two.id
    assert again.labels == {"instrument": "T1", "condition": "A"}
    assert again.context_key == "instrument=T1,condition=A"
    assert (one.current_revision, two.current_revision, again.current_revision) == (1, 1, 2)


def test_a_revision_of_a_retired_context_revives_it(db: Database,
                                                    version: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.write() as s:
        retired = retire_context(session=s, context_id=ctx.id, retired_by="ann")
    assert retired.retired_at is not None
    revived = make_context(db, version)
    assert (revived.status, revived.retired_at, revived.retired_by) == ("active", None, None)
    assert revived.current_revision == 2


def test_each_revision_is_logged_with_its_context_source_and_author(
        db: Database, version: ModelVersion, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="registry.contexts.service"):
        ctx = make_context(db, version, source="pretrained")
    assert f"context {ctx.id} (surface=steel,tool=soft) revision 1 from pretrained by " \
        "tester" in caplog.messages
