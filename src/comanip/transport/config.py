"""Where a node's Zenoh session listens and connects: loopback unless remote access is opted into.

Remote access (any endpoint off 127.0.0.0/8, ::1 or localhost) needs `allow_remote`, TLS
endpoints (`tls/HOST:PORT` or `quic/...`) and a Zenoh configuration file that sets the
TLS certificates and enables access control; see docs/transport.md.
"""

from __future__ import annotations

import ipaddress
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from comanip.errors import ConfigError, MissingDependencyError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream")
_SECURE = ("tls", "quic")


def endpoint_host(endpoint: str) -> tuple[str, str]:
    """(protocol, host) of 'proto/host:port[#...]'; ConfigError for any other form."""
    proto, sep, rest = endpoint.partition("/")
    if not sep or proto not in _PROTOCOLS or not rest:
        raise ConfigError(
            f"endpoint {endpoint!r} must be PROTOCOL/HOST:PORT with PROTOCOL one of "
            f"{', '.join(_PROTOCOLS)} (e.g. {DEFAULT_ENDPOINT})"
        )
    if proto == "unixsock-stream":
        return proto, "localhost"
    address = rest.split("#", 1)[0].split("?", 1)[0]
    host = address[1 : address.index("]")] if address.startswith("[") else address.rsplit(":", 1)[0]
    return proto, host


def is_loopback(host: str) -> bool:
    """True for localhost, 127.0.0.0/8 and ::1."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class TransportConfig:
    """A node's Zenoh endpoints and namespace; validated at construction."""

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    namespace: str = "comanip"
    allow_remote: bool = False
    zenoh_config: str | None = None  # a Zenoh JSON5 file: TLS, access control, tuning

    def __post_init__(self) -> None:
        if not self.namespace or any(c in self.namespace for c in "*$?#/ "):
            raise ConfigError(f"`namespace` must be one key chunk (no / * $ ? #), got "
                              f"{self.namespace!r}")
        if not self.listen and not self.connect:
            raise ConfigError("a node needs at least one --listen or --connect endpoint")
        remote = []
        for endpoint in (*self.listen, *self.connect):
            proto, host = endpoint_host(endpoint)
            if is_loopback(host):
                continue
            if not self.allow_remote:
                raise ConfigError(
                    f"endpoint {endpoint!r} is not on loopback: remote access is opt-in "
                    "(--allow-remote with TLS and access control, see docs/transport.md)"
                )
            if proto not in _SECURE:
                raise ConfigError(f"remote endpoint {endpoint!r} must use tls/ or quic/")
            remote.append(endpoint)
        if remote and self.zenoh_config is None:
            raise ConfigError("remote endpoints need --zenoh-config FILE with the TLS "
                              "certificates and access_control enabled")

    @property
    def mode(self) -> str:
        """'peer' for a node that listens, else 'client' (it routes through what it joins)."""
        return "peer" if self.listen else "client"

    def to_zenoh(self) -> Any:
        """The zenoh.Config: this node's endpoints, no multicast scouting, checked security."""
        try:
            import zenoh
        except ImportError as exc:
            raise MissingDependencyError(
                "the Zenoh transport needs eclipse-zenoh: pip install 'comanip[transport]'"
            ) from exc
        if self.zenoh_config is not None:
            path = Path(self.zenoh_config)
            if not path.is_file():
                raise ConfigError(f"--zenoh-config {path} does not exist")
            config = zenoh.Config.from_file(str(path))
        else:
            config = zenoh.Config()
        config.insert_json5("mode", json.dumps(self.mode))
        config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        config.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        # Multicast scouting would announce the node on every interface: peers are named.
        config.insert_json5("scouting/multicast/enabled", "false")
        # A connect endpoint may start later (nodes start in any order): keep retrying.
        config.insert_json5("connect/timeout_ms", "-1")
        config.insert_json5("connect/exit_on_failure", "false")
        config.insert_json5("connect/retry", json.dumps(
            {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}))
        if self.allow_remote and self.zenoh_config is not None:
            _check_secure(config, self.zenoh_config)
        return config


def _check_secure(config: Any, source: str) -> None:
    """Remote access: TLS certificates present and access control enabled."""

    def get(key: str) -> Any:
        try:
            return json.loads(config.get_json(key))
        except Exception:  # zenoh raises its own error type for an absent key
            return None

    missing = [
        key for key in ("transport/link/tls/root_ca_certificate",
                        "transport/link/tls/listen_certificate",
                        "transport/link/tls/listen_private_key")
        if not get(key)
    ]
    if missing:
        raise ConfigError(f"{source}: remote access needs {', '.join(missing)}")
    if get("access_control/enabled") is not True:
        raise ConfigError(f"{source}: remote access needs access_control.enabled = true")
