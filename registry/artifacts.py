"""A content-addressed artifact store: bytes in, sha256 out, the digest checked at every load.

Files live at ``<root>/sha256/<first two hex>/<digest>``. The name is the digest of the
content, so duplicates are stored once, and a file whose bytes no longer hash to its name
(disk corruption, tampering, a half-copied backup) is refused rather than loaded.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Protocol, runtime_checkable

from registry.base import check_sha256
from registry.errors import ArtifactIntegrityError, InvalidError, NotFoundError

log = logging.getLogger(__name__)
_CHUNK = 1 << 20


def sha256_bytes(data: bytes) -> str:
    """Return the hex sha256 of some bytes."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    """Return the hex sha256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(_CHUNK), b""):
            digest.update(chunk)
    return digest.hexdigest()


@runtime_checkable
class ArtifactStore(Protocol):
    """Where artifacts live; the registry stores only their digests."""

    def put(self, data: bytes | Path) -> str:
        """Store bytes or a file's content and return its sha256."""
        ...

    def get(self, sha256: str) -> bytes:
        """Return the content with this digest, verified; raise if missing or corrupt."""
        ...

    def exists(self, sha256: str) -> bool:
        """Return whether content with this digest is stored."""
        ...


class LocalArtifactStore:
    """An ArtifactStore on a local directory."""

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root).expanduser().resolve()

    def __repr__(self) -> str:
        return f"LocalArtifactStore({str(self.root)!r})"

    def path_for(self, sha256: str) -> Path:
        """Return where the content with this digest lives (inside the root, always)."""
        check_sha256(sha256)
        path = (self.root / "sha256" / sha256[:2] / sha256).resolve()
        # The digest check already forbids separators; this guards against symlinked dirs.
        if not path.is_relative_to(self.root):
            raise InvalidError(f"artifact path {path} escapes the store root {self.root}")
        return path

    def put(self, data: bytes | Path) -> str:
        """Store bytes or a file's content atomically and return its sha256."""
        if isinstance(data, Path):
            data = data.read_bytes()
        digest = sha256_bytes(data)
        target = self.path_for(digest)
        if target.exists() and sha256_file(target) == digest:
            return digest
        target.parent.mkdir(parents=True, exist_ok=True)
        # Write a temporary file in the same directory and rename: readers never see a
        # partial file, and two writers of the same content both end with a good file.
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".tmp-")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        log.debug("stored artifact %s (%d bytes)", digest, len(data))
        return digest

    def exists(self, sha256: str) -> bool:
        """Return whether content with this digest is stored (without verifying it)."""
        return self.path_for(sha256).is_file()

    def get(self, sha256: str) -> bytes:
        """Return the verified content with this digest (fail closed on a mismatch)."""
        path = self.path_for(sha256)
        try:
            data = path.read_bytes()
        except FileNotFoundError as exc:
            raise NotFoundError(
                f"artifact {sha256} is not in the store at {path}; re-register or restore it "
                "from a backup", sha256=sha256, path=str(path)) from exc
        actual = sha256_bytes(data)
        if actual != sha256:
            raise ArtifactIntegrityError(
                f"artifact file {path} is corrupt: expected sha256 {sha256}, found {actual}; "
                "refusing to load it (restore the file or re-register the model)",
                path=str(path), expected=sha256, actual=actual)
        return data

    def open(self, sha256: str) -> BinaryIO:
        """Return a binary stream of the verified content with this digest."""
        import io

        return io.BytesIO(self.get(sha256))
