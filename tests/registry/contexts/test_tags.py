"""Tags of a context: set, replaced, deleted, shown wherever the context is read."""

from __future__ import annotations

import pytest

from registry.contexts.service import (
    delete_context_tag,
    get_context,
    list_contexts,
    retire_context,
    set_context_tag,
)
from registry.db import Database
from registry.errors import InvalidError, NotFoundError
from registry.models.entities import ModelVersion

from ..factories import make_context


def test_tags_are_set_replaced_and_shown_with_the_context(db: Database,
                                                          version: ModelVersion) -> None:
    ctx = make_context(db, version)
    untagged = make_context(db, version, "wood", "hard")
    with db.write() as s:
        set_context_tag(session=s, context_id=ctx.id, key="ticket", value="T-1", set_by="ann")
        tagged = set_context_tag(session=s, context_id=ctx.id, key="by", value="ann",
                                 set_by="ann")
        assert tagged.tags == {"by": "ann", "ticket": "T-1"}
        again = set_context_tag(session=s, context_id=ctx.id, key="ticket", value="T-2",
                                set_by="bob")
    assert again.tags == {"by": "ann", "ticket": "T-2"}
    assert again.current == ctx.current
    with db.read() as s:
        assert get_context(session=s, model_version_id=version.id, surface="steel",
                           tool="soft").tags == {"by": "ann", "ticket": "T-2"}
        assert [c.tags for c in list_contexts(session=s)] == [again.tags, {}]
    assert untagged.tags == {}


def test_a_retired_context_can_be_tagged(db: Database, version: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.write() as s:
        retire_context(session=s, context_id=ctx.id, retired_by="ann")
        tagged = set_context_tag(session=s, context_id=ctx.id, key="why", value="drift",
                                 set_by="ann")
    assert (tagged.status, tagged.tags) == ("retired", {"why": "drift"})


def test_a_deleted_tag_is_gone_and_deleting_it_again_is_not_found(
        db: Database, version: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.write() as s:
        set_context_tag(session=s, context_id=ctx.id, key="a", value="1", set_by="ann")
        set_context_tag(session=s, context_id=ctx.id, key="b", value="2", set_by="ann")
        left = delete_context_tag(session=s, context_id=ctx.id, key="a")
    assert left.tags == {"b": "2"}
    assert left.id == ctx.id
    with db.write() as s, pytest.raises(NotFoundError) as err:
        delete_context_tag(session=s, context_id=ctx.id, key="a")
    assert err.value.details == {"key": "a"}
    assert f"context {ctx.id} has no tag 'a'" in str(err.value)


def test_tags_of_an_unknown_context_are_not_found(db: Database) -> None:
    with db.write() as s:
        with pytest.raises(NotFoundError) as err:
            set_context_tag(session=s, context_id=7, key="a", value="1", set_by="ann")
        assert err.value.details == {"context_id": 7}
        with pytest.raises(NotFoundError) as err:
            delete_context_tag(session=s, context_id=7, key="a")
        assert err.value.details == {"context_id": 7}


def test_an_invalid_tag_key_is_refused(db: Database, version: ModelVersion) -> None:
    ctx = make_context(db, version)
    with db.write() as s, pytest.raises(InvalidError) as err:
        set_context_tag(session=s, context_id=ctx.id, key=" bad", value="1", set_by="ann")
    assert err.value.details["field"] == "key"
