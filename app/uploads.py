"""Reading uploaded files within the configured limits."""

from __future__ import annotations

from fastapi import UploadFile

from app.errors import PayloadTooLargeError
from app.jobs.flows import Upload
from app.settings import Settings
from app.validation import safe_filename
from registry.errors import InvalidError


async def read_uploads(files: list[UploadFile], settings: Settings) -> list[Upload]:
    """Return the files' names and bytes; refuse too many, too large or duplicate names."""
    if len(files) > settings.max_upload_files:
        raise PayloadTooLargeError(f"{len(files)} files exceed the limit of "
                                   f"{settings.max_upload_files} per request")
    out: list[Upload] = []
    names: set[str] = set()
    for f in files:
        name = safe_filename(f.filename)
        if name in names:
            raise InvalidError(f"two uploaded files are named {name!r}; names must differ",
                               file=name)
        names.add(name)
        data = await f.read(settings.max_request_bytes + 1)
        if len(data) > settings.max_request_bytes:
            raise PayloadTooLargeError(f"file {name!r} exceeds {settings.max_request_bytes} "
                                       "bytes", file=name)
        out.append(Upload(filename=name, data=data))
    return out
