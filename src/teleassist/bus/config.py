"""Bus configuration and its translation to a Zenoh configuration.

The embedded default is peer-to-peer on loopback with no router: every peer
listens on the *rendezvous* endpoint (the first one to bind it holds it;
the others tolerate the bind failure) plus an ephemeral loopback port, and
connects to the rendezvous. Gossip then meshes the peers directly, so the
bus survives the death of whichever peer held the rendezvous, and a
restarted peer finds the others again. Multicast scouting is off: nothing
is announced beyond loopback.

For several machines use ``mode = "client"`` with the router's endpoints in
``connect`` (see ``deploy/``).
"""

from __future__ import annotations

import json
from typing import Annotated, Literal

import msgspec
import zenoh

from teleassist.bus.history import DEFAULT_HISTORY, History
from teleassist.schemas import Stream

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"

Endpoint = Annotated[
    str, msgspec.Meta(pattern=r"^(tcp|udp|tls|quic|unixsock-stream)/.+$", description="A Zenoh locator, e.g. tcp/127.0.0.1:7447")
]


class BusConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """How a service joins the bus."""

    mode: Literal["peer", "client"] = "peer"
    """peer: loopback mesh without a router (default); client: through the routers in ``connect``."""
    rendezvous: Endpoint = DEFAULT_ENDPOINT
    """peer mode: the endpoint every peer listens on (if free) and connects to."""
    listen: list[Endpoint] = []
    """Extra listen endpoints (peer mode). Loopback only unless you mean to expose the bus."""
    connect: list[Endpoint] = []
    """client mode: router endpoints; peer mode: extra peers to connect to."""
    multicast_scouting: bool = False
    """Announce and discover peers by UDP multicast. Off: explicit endpoints only."""
    tls_root_ca: str = ""
    """client mode with tls/ endpoints: CA certificate that signs the router's certificate."""
    tls_cert: str = ""
    """Client certificate for mutual TLS (optional)."""
    tls_key: str = ""
    """Private key of ``tls_cert``."""
    username: str = ""
    """User for the router's access control (usrpwd authentication)."""
    password: str = ""
    """Password of ``username``; prefer the environment variable TELEASSIST_BUS_PASSWORD."""
    history: dict[str, History] = {}
    """Per stream (``[bus.history.raw]``): what publishers keep for a recorder that missed it; the rest keep
    :data:`~teleassist.bus.history.DEFAULT_HISTORY`."""

    def __post_init__(self) -> None:
        unknown = sorted(set(self.history) - set(Stream))
        if unknown:
            raise msgspec.ValidationError(f"bus.history: unknown stream {unknown[0]!r}; one of {', '.join(s.value for s in Stream)}")

    def history_of(self, stream: Stream) -> History:
        """The history of ``stream``: this deployment's, or the default."""
        return self.history.get(stream.value) or DEFAULT_HISTORY[stream]

    def endpoints(self) -> tuple[list[str], list[str]]:
        """The (listen, connect) endpoint lists this config opens."""
        if self.mode == "client":
            if not self.connect:
                raise ValueError("bus.mode = 'client' needs at least one router endpoint in bus.connect")
            return [], list(self.connect)
        loopback_any = self.rendezvous.rsplit(":", 1)[0] + ":0"
        listen = [self.rendezvous, *self.listen, loopback_any]
        return list(dict.fromkeys(listen)), list(dict.fromkeys([self.rendezvous, *self.connect]))

    def zenoh(self) -> zenoh.Config:
        """The zenoh.Config for this bus configuration."""
        listen, connect = self.endpoints()
        conf = zenoh.Config()
        put = lambda path, value: conf.insert_json5(path, json.dumps(value))  # noqa: E731
        put("mode", self.mode)
        put("scouting/multicast/enabled", self.multicast_scouting)
        # every sample carries its publisher's clock: a history query asks for samples no older than an age
        put("timestamping/enabled", {"router": True, "peer": True, "client": True})
        put("connect/endpoints", connect)
        # a peer never waits for the rendezvous (it may be the one to hold it); a
        # client fails after 5 s so its supervisor (or compose) restarts it
        put("connect/timeout_ms", 5000 if self.mode == "client" else -1)
        put("connect/exit_on_failure", self.mode == "client")
        put("connect/retry", {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2})
        if listen:
            put("listen/endpoints", listen)
            put("listen/exit_on_failure", False)
        if self.tls_root_ca:
            put("transport/link/tls/root_ca_certificate", self.tls_root_ca)
        if self.tls_cert:
            put("transport/link/tls/connect_certificate", self.tls_cert)
            put("transport/link/tls/connect_private_key", self.tls_key)
            put("transport/link/tls/enable_mtls", True)
        if self.username:
            put("transport/auth/usrpwd/user", self.username)
            put("transport/auth/usrpwd/password", self.password)
        return conf
