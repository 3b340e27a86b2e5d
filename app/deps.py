"""Dependencies of the routes, as ``Annotated`` aliases: services, sessions, access."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from app.state import Services
from registry.errors import AuthenticationError, PermissionDeniedError
from registry.keys.service import ApiKey, Scope, verify_api_key

_bearer = HTTPBearer(auto_error=False, description="An API key: `Authorization: Bearer tfk_…`")


def get_services(request: Request) -> Services:
    """Return the process's services."""
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]


def read_session(services: ServicesDep) -> Iterator[Session]:
    """Yield a read-only session."""
    with services.db.read() as session:
        yield session


def write_session(services: ServicesDep) -> Iterator[Session]:
    """Yield a session committed after the route returns (before the response is sent)."""
    with services.db.write() as session:
        yield session


ReadSession = Annotated[Session, Depends(read_session)]
WriteSession = Annotated[Session, Depends(write_session)]
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]


@dataclass(frozen=True)
class Principal:
    """Who makes a request: an API key, or anonymous (open reads)."""

    key: ApiKey | None

    @property
    def name(self) -> str:
        """Return the actor recorded in the registry's ``created_by`` fields."""
        return f"{self.key.name} (key {self.key.id})"[:128] if self.key else "anonymous"


def _verify(services: Services, token: str) -> ApiKey:
    def load() -> ApiKey:
        with services.db.read() as session:
            return verify_api_key(session=session, token=token)

    # Keyed by the token's hash so no plain token is kept in memory longer than needed.
    return services.keys.get_or_load(hashlib.sha256(token.encode()).hexdigest(), load)


def authorise(services: Services, credentials: HTTPAuthorizationCredentials | None,
              scope: Scope) -> Principal:
    """Return the principal for a request needing ``scope``, or raise 401/403 errors."""
    if credentials is None or not credentials.credentials:
        if scope == "read" and not services.settings.read_requires_key:
            return Principal(key=None)
        raise AuthenticationError(f"this needs an API key with scope {scope!r}: send "
                                  "'Authorization: Bearer tfk_…' (create one with "
                                  "`tipforce keys create`)")
    key = _verify(services, credentials.credentials)
    if not key.allows(scope):
        raise PermissionDeniedError(
            f"API key {key.id} ({key.name}) has scopes {', '.join(key.scopes)}; this needs "
            f"{scope!r}", key_id=key.id, needed=scope)
    return Principal(key=key)


def _read(services: ServicesDep, credentials: Credentials) -> Principal:
    return authorise(services, credentials, "read")


def _write(services: ServicesDep, credentials: Credentials) -> Principal:
    return authorise(services, credentials, "write")


def _admin(services: ServicesDep, credentials: Credentials) -> Principal:
    return authorise(services, credentials, "admin")


ReadAccess = Annotated[Principal, Depends(_read)]
WriteAccess = Annotated[Principal, Depends(_write)]
AdminAccess = Annotated[Principal, Depends(_admin)]
