"""Per-client budgets shared by REST, gRPC and streams: request rate, stream opens, streams.

A client is who a request proves to be: the id of a verified API key, or, for anonymous
clients (no key, a key that does not verify, any other ``Authorization`` scheme), the
peer address. Never a raw header: a new header per request would be a new client.

::

    Budgets
    ├── requests   token bucket per client: every HTTP request, gRPC call and stream open
    ├── lookups    token bucket per address: key verifications that miss the key cache
    ├── opens      token bucket per client: stream opens per second
    ├── streams    open streams per client (per key / per anonymous address), and all
    │              anonymous streams together, so keyed clients always find a slot
    ├── pending    stream sockets per address that have not sent their open message yet
    └── in_flight  HTTP requests and gRPC calls a client has running at once (each may
                   hold a body of up to the size limit)

One ``Budgets`` per process (``Services.budgets``): a key's budget is the same whichever
protocol it spends it on.
"""

from __future__ import annotations

import functools
import ipaddress
import threading
import time
from dataclasses import dataclass

from app.errors import RateLimitedError
from app.settings import Settings
from registry.services import ApiKey

__all__ = ["Budgets", "Client", "Holdings", "StreamCaps", "TokenBuckets"]

_MAX_CLIENTS = 100_000  # bound memory under an address scan


@dataclass(frozen=True)
class Client:
    """Who a budget is charged to: a verified key, or an anonymous peer address."""

    key: ApiKey | None
    address: str

    @property
    def id(self) -> str:
        """Return the budget's key: ``k:<key id>``, or ``a:<address>`` (an IPv6 address's
        /64 network: one host picks any address in it)."""
        return f"k:{self.key.id}" if self.key is not None else f"a:{_network(self.address)}"


@functools.lru_cache(maxsize=4096)
def _network(address: str) -> str:
    """Return the address an anonymous budget is kept for: IPv4 as it is, IPv6 by /64."""
    try:
        ip = ipaddress.ip_address(address)
    except ValueError:
        return address  # "unknown", a unix socket path
    if isinstance(ip, ipaddress.IPv6Address):
        if ip.ipv4_mapped is not None:  # ::ffff:10.0.0.1 is 10.0.0.1
            return str(ip.ipv4_mapped)
        return str(ipaddress.ip_network(f"{ip}/64", strict=False))
    return str(ip)


class TokenBuckets:
    """A token bucket per client id: ``rate_per_s`` tokens a second, at most ``burst``."""

    def __init__(self, rate_per_s: float, burst: int) -> None:
        self.rate, self.burst = rate_per_s, float(burst)
        self._buckets: dict[str, tuple[float, float]] = {}
        self._lock = threading.Lock()

    @property
    def enabled(self) -> bool:
        """Return whether the buckets limit anything (a rate of 0 turns them off)."""
        return self.rate > 0

    def take(self, client: str) -> float:
        """Take a token; return 0 when allowed, else the seconds until one is free."""
        if self.rate <= 0:
            return 0.0
        now = time.monotonic()
        with self._lock:
            tokens, last = self._buckets.get(client, (self.burst, now))
            tokens = min(self.burst, tokens + (now - last) * self.rate)
            if tokens >= 1:
                self._buckets[client] = (tokens - 1, now)
                return 0.0
            if len(self._buckets) >= _MAX_CLIENTS:
                self._buckets.clear()
            self._buckets[client] = (tokens, now)
            return (1 - tokens) / self.rate


class StreamCaps:
    """Open streams per client, and all anonymous ones together."""

    def __init__(self, *, per_key: int, per_address: int, anonymous: int) -> None:
        self.per_key, self.per_address, self.anonymous = per_key, per_address, anonymous
        self._open: dict[str, int] = {}
        self._anonymous = 0
        self._lock = threading.Lock()

    def count(self, client: Client) -> int:
        """Return the streams a client holds open now."""
        with self._lock:
            return self._open.get(client.id, 0)

    def acquire(self, client: Client) -> None:
        """Count one more open stream of ``client``, or raise RateLimitedError."""
        anonymous = client.key is None
        cap = self.per_address if anonymous else self.per_key
        with self._lock:
            held = self._open.get(client.id, 0)
            if held >= cap:
                who = (f"address {client.address}" if anonymous
                       else f"API key {client.key.id}" if client.key else "")
                setting = ("TIPFORCE_MAX_STREAMS_PER_ADDRESS" if anonymous
                           else "TIPFORCE_MAX_STREAMS_PER_KEY")
                raise RateLimitedError(f"{who} holds {held} open streams, its limit "
                                       f"({setting}); close one first", retry_after_s=1.0)
            if anonymous and self._anonymous >= self.anonymous:
                raise RateLimitedError(
                    f"{self._anonymous} anonymous streams are open, the limit for clients "
                    "without an API key (TIPFORCE_MAX_ANONYMOUS_STREAMS); send a key "
                    "or retry later", retry_after_s=1.0)
            self._open[client.id] = held + 1
            self._anonymous += anonymous

    def release(self, client: Client) -> None:
        """Count one stream of ``client`` closed."""
        with self._lock:
            _give_back(self._open, client.id)
            if client.key is None:
                self._anonymous = max(0, self._anonymous - 1)


def _give_back(counts: dict[str, int], client_id: str) -> None:
    """Count one of ``client_id``'s holdings given back (forgetting a client at zero)."""
    held = counts.get(client_id, 0) - 1
    if held > 0:
        counts[client_id] = held
    else:
        counts.pop(client_id, None)


class Holdings:
    """How many of something each client holds at once (requests in flight, stream sockets
    not yet opened), with a cap per key and per anonymous address."""

    def __init__(self, *, what: str, per_key: int, per_address: int,
                 settings: tuple[str, str], advice: str) -> None:
        self.what, self.per_key, self.per_address = what, per_key, per_address
        self.settings, self.advice = settings, advice
        self._held: dict[str, int] = {}
        self._lock = threading.Lock()

    def acquire(self, client: Client) -> None:
        """Count one more held by ``client``, or raise RateLimitedError."""
        anonymous = client.key is None
        cap = self.per_address if anonymous else self.per_key
        with self._lock:
            held = self._held.get(client.id, 0)
            if held >= cap:
                who = f"address {client.address}" if client.key is None else \
                    f"API key {client.key.id}"
                raise RateLimitedError(
                    f"{who} holds {held} {self.what}, its limit "
                    f"({self.settings[1] if anonymous else self.settings[0]}); "
                    f"{self.advice}", retry_after_s=1.0)
            self._held[client.id] = held + 1

    def release(self, client: Client) -> None:
        """Count one held by ``client`` given back."""
        with self._lock:
            _give_back(self._held, client.id)


class Budgets:
    """The process's per-client budgets (see the module docstring)."""

    def __init__(self, settings: Settings) -> None:
        self.requests = TokenBuckets(settings.rate_limit_per_s, settings.rate_limit_burst)
        # Key look-ups that miss the cache, per address: random tokens cost the database
        # no more than this, and a flood of anonymous requests spends none of it.
        self.lookups = TokenBuckets(settings.rate_limit_per_s, settings.rate_limit_burst)
        self.opens = TokenBuckets(settings.stream_opens_per_s, settings.stream_open_burst)
        self.streams = StreamCaps(per_key=settings.max_streams_per_key,
                                  per_address=settings.max_streams_per_address,
                                  anonymous=settings.max_anonymous_streams)
        self.pending = Holdings(
            what="stream sockets without an open message",
            per_key=settings.max_pending_sockets_per_address,
            per_address=settings.max_pending_sockets_per_address,
            settings=("TIPFORCE_MAX_PENDING_SOCKETS_PER_ADDRESS",) * 2,
            advice="send the open message first")
        self.in_flight = Holdings(
            what="requests in flight", per_key=settings.max_requests_in_flight_per_key,
            per_address=settings.max_requests_in_flight_per_address,
            settings=("TIPFORCE_MAX_REQUESTS_IN_FLIGHT_PER_KEY",
                      "TIPFORCE_MAX_REQUESTS_IN_FLIGHT_PER_ADDRESS"),
            advice="wait for an answer before sending more")

    def charge(self, client: Client) -> None:
        """Take one request from the client's budget, or raise RateLimitedError (429)."""
        wait = self.requests.take(client.id)
        if wait > 0:
            raise RateLimitedError(f"too many requests; retry in {wait:.2f} s "
                                   "(TIPFORCE_RATE_LIMIT_PER_S)", retry_after_s=wait)

    def open_stream(self, client: Client) -> None:
        """Take a stream slot of the client (an open costs a request and an open token
        first), or raise RateLimitedError; ``streams.release`` gives the slot back."""
        self.charge(client)
        wait = self.opens.take(client.id)
        if wait > 0:
            raise RateLimitedError(f"too many stream opens; retry in {wait:.2f} s "
                                   "(TIPFORCE_STREAM_OPENS_PER_S)", retry_after_s=wait)
        self.streams.acquire(client)
