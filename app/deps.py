"""Dependencies of the routes, as ``Annotated`` aliases: services, the registry, access.

Routes call ``RegistryDep`` (``registry.services.Registry``), whose methods own their
transactions and drop the caches after the commit (its commit hooks); no route opens a
session of its own.

Services and access checks are ``async`` so a request does not hop to a worker thread
for each of them: on a loaded 2-core machine every hop can wait a scheduler time slice.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends, Request
from fastapi.dependencies.models import Dependant
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from app.budgets import Client
from app.errors import DATABASE_ERRORS
from app.serving.dataplane import DataPlane
from app.state import Services
from registry.errors import AuthenticationError, PermissionDeniedError, RegistryError
from registry.services import ApiKey, Registry, Scope

_bearer = HTTPBearer(auto_error=False, description="An API key: `Authorization: Bearer tfk_…`")


async def get_services(request: Request) -> Services:
    """Return the process's services."""
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]


async def get_registry(request: Request) -> Registry:
    """Return the process's registry (each method is its own unit of work)."""
    services: Services = request.app.state.services
    return services.registry


RegistryDep = Annotated[Registry, Depends(get_registry)]


async def get_dataplane(request: Request) -> DataPlane:
    """Return the process's data plane (built once with the services)."""
    services: Services = request.app.state.services
    return services.dataplane


DataPlaneDep = Annotated[DataPlane, Depends(get_dataplane)]


Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]


@dataclass(frozen=True)
class Principal:
    """Who makes a request: an API key, or anonymous (open reads)."""

    key: ApiKey | None

    @property
    def name(self) -> str:
        """Return the actor recorded in the registry's ``created_by`` fields."""
        return f"{self.key.name} (key {self.key.id})"[:128] if self.key else "anonymous"


def _loader(services: Services, token: str) -> Callable[[], ApiKey]:
    def load() -> ApiKey:
        return services.registry.verify_api_key(token)

    return load


async def _verified(services: Services, token: str) -> ApiKey:
    """Return the key a token proves (raise AuthenticationError); a cached one costs no
    thread hop, only a miss does."""
    # Keyed by the token's hash so no plain token is kept in memory longer than needed.
    digest = hashlib.sha256(token.encode()).hexdigest()
    key = services.keys.peek(digest)
    if key is None:
        key = await run_in_threadpool(services.keys.get_or_load, digest,
                                      _loader(services, token))
    return key


async def authorise_async(services: Services,
                          credentials: HTTPAuthorizationCredentials | None,
                          scope: Scope) -> Principal:
    """Return the principal for a request needing ``scope``, or raise 401/403 errors."""
    anonymous = _anonymous(services, credentials, scope)
    if anonymous is not None:
        return anonymous
    assert credentials is not None
    return _check_scope(await _verified(services, credentials.credentials), scope)


def bearer_token(authorization: str | None) -> str | None:
    """Return the token of an ``Authorization: Bearer <token>`` value (None otherwise)."""
    scheme, _, token = (authorization or "").strip().partition(" ")
    return (token.strip() or None) if scheme.lower() == "bearer" else None


async def identify(services: Services, token: str | None, address: str) -> Client:
    """Return who a request proves to be, for its budgets: its verified key, else its address.

    A token that does not verify is anonymous (the route then answers 401). An address
    whose look-up budget is spent gets no key look-up at all: guessing keys costs the
    database no more than that budget.
    """
    anonymous = Client(key=None, address=address)
    if not token:
        return anonymous
    if services.keys.peek(hashlib.sha256(token.encode()).hexdigest()) is None \
            and services.budgets.lookups.take(anonymous.id) > 0:
        return anonymous
    try:
        return Client(key=await _verified(services, token), address=address)
    except (RegistryError, *DATABASE_ERRORS):
        return anonymous  # the route's own check answers 401, or 503 for the database


def _anonymous(services: Services, credentials: HTTPAuthorizationCredentials | None,
               scope: Scope) -> Principal | None:
    if credentials is None or not credentials.credentials:
        if scope == "read" and not services.settings.read_requires_key:
            return Principal(key=None)
        raise AuthenticationError(f"this needs an API key with scope {scope!r}: send "
                                  "'Authorization: Bearer tfk_…' (create one with "
                                  "`tipforce keys create`)")
    return None


def _check_scope(key: ApiKey, scope: Scope) -> Principal:
    if not key.allows(scope):
        raise PermissionDeniedError(
            f"API key {key.id} ({key.name}) has scopes {', '.join(key.scopes)}; this needs "
            f"{scope!r}", key_id=key.id, needed=scope)
    return Principal(key=key)


#: Where ``ClientGate`` (app/limits.py) leaves the client it identified, in the ASGI scope.
CLIENT_STATE = "tipforce_client"


async def admit(services: Services, client: Client | None,
                credentials: HTTPAuthorizationCredentials | None, scope: Scope) -> Principal:
    """Return the principal of a request whose key the gate verified already, else check."""
    if client is not None and client.key is not None:
        return _check_scope(client.key, scope)
    return await authorise_async(services, credentials, scope)


def _gate_client(request: Request) -> Client | None:
    client: Client | None = request.scope.get("state", {}).get(CLIENT_STATE)
    return client


async def _read(request: Request, services: ServicesDep, credentials: Credentials) -> Principal:
    return await admit(services, _gate_client(request), credentials, "read")


async def _write(request: Request, services: ServicesDep, credentials: Credentials
                 ) -> Principal:
    return await admit(services, _gate_client(request), credentials, "write")


async def _admin(request: Request, services: ServicesDep, credentials: Credentials
                 ) -> Principal:
    return await admit(services, _gate_client(request), credentials, "admin")


_SCOPE_OF: dict[Callable[..., Any], Scope] = {_read: "read", _write: "write", _admin: "admin"}
_RANK: dict[Scope, int] = {"read": 0, "write": 1, "admin": 2}


def needed_scope(dependant: Dependant) -> Scope | None:
    """Return the scope a route's dependencies check (the highest), None for open routes."""
    found = [_SCOPE_OF[d.call] for d in _walk(dependant) if d.call in _SCOPE_OF]
    return max(found, key=_RANK.__getitem__) if found else None


def _walk(dependant: Dependant) -> Iterator[Dependant]:
    for dep in dependant.dependencies:
        yield dep
        yield from _walk(dep)


ReadAccess = Annotated[Principal, Depends(_read)]
WriteAccess = Annotated[Principal, Depends(_write)]
AdminAccess = Annotated[Principal, Depends(_admin)]
