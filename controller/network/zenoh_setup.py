"""Zenoh sessions the pantilt way: explicit endpoints, multicast scouting off unless asked for.

The only module that imports `zenoh` (lazily: the package is the optional extra `pantilt[zenoh]`).
TLS, access control and anything else Zenoh knows pass through a Zenoh configuration file
(`--zenoh-config FILE`, JSON5); the flags given with it still apply on top of it.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from typing import Any

from ..errors import UsageError
from ..settings.head_keys import name_problem

DEFAULT_PREFIX = "pantilt"
# proto/address, as Zenoh spells an endpoint (tcp/127.0.0.1:7447, udp/..., tls/host:port, unixsock-stream/path)
_ENDPOINT_RE = re.compile(r"^[a-z][a-z0-9-]*/\S+$")
ENDPOINT_GRAMMAR = "PROTOCOL/ADDRESS such as tcp/127.0.0.1:7447, tls/host:7447 or unixsock-stream/path"
# Where a session listens when neither the flags nor a configuration file say: loopback only (Zenoh's
# own default, tcp/[::]:0, is every interface). A served head takes Zenoh's usual port; a client
# listens nowhere (it connects).
DEFAULT_SERVE_LISTEN = "tcp/127.0.0.1:7447"
LEASE_MS = 1000          # a silent link is dropped after this (Zenoh's default 10 s): the dead-man's reaction
CLIENT_CONNECT_TIMEOUT_MS = 3000


def zenoh_module():
    """The `zenoh` package, or a UsageError saying how to install it."""
    try:
        import zenoh
    except ImportError:
        raise UsageError("Zenoh is not installed: pip install 'pantilt[zenoh]' (the eclipse-zenoh package)") from None
    return zenoh


@dataclass(frozen=True)
class NetworkOptions:
    """How to join the network: endpoints, mode, scouting, an optional Zenoh configuration file."""

    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    scout: bool = False
    mode: str = "peer"
    prefix: str = DEFAULT_PREFIX
    extra: dict[str, Any] = field(default_factory=dict)   # more json5 keys (tests, benchmarks)

    def __post_init__(self):
        for flag, endpoints in (("--connect", self.connect), ("--listen", self.listen)):
            for endpoint in endpoints:
                if not _ENDPOINT_RE.match(endpoint):
                    raise UsageError(f"{flag} {endpoint!r}: not an endpoint; give {ENDPOINT_GRAMMAR}")
        if self.mode not in ("peer", "client"):
            raise UsageError(f"--mode {self.mode!r}: give peer or client")
        check_prefix(self.prefix)


def check_prefix(prefix: str) -> None:
    parts = prefix.split("/")
    if not prefix or any(name_problem(p) for p in parts):
        raise UsageError(f"--prefix {prefix!r}: give one or more names joined by `/` "
                         "(letters, digits, `_`, `-`, `.`; no wildcards)")


def check_name(name: str, flag: str = "--name") -> str:
    problem = name_problem(name)
    if problem:
        raise UsageError(f"{flag}: {problem}")
    return name


def default_head_name(config_name: str | None) -> str:
    """The configuration's `name`, else this host's name made into a key chunk."""
    if config_name:
        return config_name
    # socket here, not at the top: `pantilt move-to` imports this module for its flags
    import socket

    host = re.sub(r"[^A-Za-z0-9_.-]", "-", socket.gethostname().split(".")[0]) or "head"
    return host[:63] if host[0] not in ".-" else "h" + host[:62]


def zenoh_config(options: NetworkOptions, *, serving: bool):
    """A `zenoh.Config`: the file's (if any), then mode, scouting and the endpoints of the flags."""
    zenoh = zenoh_module()
    if options.config_file:
        try:
            config = zenoh.Config.from_file(options.config_file)
        except Exception as err:   # zenoh.ZError: the file's own message (line, key)
            raise UsageError(f"--zenoh-config {options.config_file}: {_first_line(err)}") from None
    else:
        config = zenoh.Config()
    settings: dict[str, Any] = {"mode": options.mode}
    if not options.scout:
        settings["scouting/multicast/enabled"] = False
    if options.connect:
        settings["connect/endpoints"] = list(options.connect)
    if options.listen:
        settings["listen/endpoints"] = list(options.listen)
    elif not options.config_file:
        settings["listen/endpoints"] = [DEFAULT_SERVE_LISTEN] if serving else []
    if not options.config_file:
        settings["transport/link/tx/lease"] = LEASE_MS
        if not serving:   # a client goes on with the endpoints that answer (a missing head is said by name)
            settings["connect/timeout_ms"] = CLIENT_CONNECT_TIMEOUT_MS
            settings["connect/exit_on_failure"] = False
    settings.update(options.extra)
    for key, value in settings.items():
        try:
            config.insert_json5(key, json.dumps(value))
        except Exception as err:
            raise UsageError(f"Zenoh configuration {key}: {_first_line(err)}") from None
    return config


def exposure(config) -> tuple[list[str], bool]:
    """(the endpoints a session would listen on beyond this machine, whether the configuration
    authenticates who connects: a user/password or every such endpoint TLS or QUIC)."""
    listen = json.loads(config.get_json("listen/endpoints") or "[]")
    if isinstance(listen, dict):        # per mode: {"router": [...], "peer": [...]}
        mode = json.loads(config.get_json("mode") or '"peer"') or "peer"
        listen = listen.get(mode, [])
    wide = [endpoint for endpoint in listen if not _local_endpoint(endpoint)]
    usrpwd = json.loads(config.get_json("transport/auth/usrpwd") or "{}") or {}
    authenticated = bool(usrpwd.get("user")) or bool(wide) and all(e.split("/", 1)[0] in ("tls", "quic")
                                                                    for e in wide)
    return wide, authenticated


def _local_endpoint(endpoint: str) -> bool:
    import ipaddress

    protocol, _, address = endpoint.partition("/")
    if protocol.startswith("unixsock") or protocol == "unixpipe":
        return True
    host = address.rsplit(":", 1)[0].strip("[]").split("%")[0]
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False         # a host name, [::], 0.0.0.0: beyond this machine


def check_exposure(options: NetworkOptions, *, serving: bool):
    """(config, the endpoints beyond loopback); UsageError when they are not authenticated."""
    config = zenoh_config(options, serving=serving)
    if serving:
        check_usrpwd_listener(config, options.config_file)
    wide, authenticated = exposure(config)
    if wide and not authenticated:
        raise UsageError(f"listening on {', '.join(wide)} would let anyone who can reach it command the head: "
                         "listen on loopback (the default), or give --zenoh-config FILE with authentication "
                         "(transport/auth/usrpwd, or tls/ endpoints with certificates)")
    return config, wide


def check_usrpwd_listener(config, config_file: str | None) -> None:
    """UsageError for a served head whose usrpwd has a user but no dictionary_file: Zenoh then
    starts, yet refuses every client (a listener checks who connects against that file alone)."""
    usrpwd = json.loads(config.get_json("transport/auth/usrpwd") or "{}") or {}
    if (usrpwd.get("user") or usrpwd.get("password")) and not usrpwd.get("dictionary_file"):
        raise UsageError(f"--zenoh-config {config_file}: transport/auth/usrpwd has no dictionary_file: a served "
                         "head checks each client's user and password against that file (one user:password a "
                         "line) and without it refuses every client; add dictionary_file: \"FILE\"")


def open_session(options: NetworkOptions, *, serving: bool, warn=None):
    """An open Zenoh session (the caller closes it); UsageError for endpoints Zenoh refuses, and
    for listening beyond loopback without authentication (a head anyone on the network could steer):
    that needs a Zenoh configuration file with a user/password (transport/auth/usrpwd) or TLS
    endpoints; it is then served with a warning (to `warn`)."""
    zenoh = zenoh_module()
    config, wide = check_exposure(options, serving=serving)
    if wide and warn is not None:
        warn(f"warning: listening beyond this machine on {', '.join(wide)} (authenticated by the Zenoh "
             "configuration file); keep its credentials private")
    try:
        return zenoh.open(config)
    except Exception as err:
        where = " ".join(f"--connect {e}" for e in options.connect) or "the configured endpoints"
        raise UsageError(f"cannot open a Zenoh session ({where}): {_first_line(err)}") from None


def link_problem(session, options: NetworkOptions) -> str | None:
    """Why nothing could answer, when this session has no Zenoh link at all (None: it has one)."""
    try:
        linked = any(True for _ in session.info.peers_zid()) or any(True for _ in session.info.routers_zid())
    except Exception:     # a closed session: nothing to add
        return None
    if linked or not options.connect:
        return None
    return (f"no Zenoh link to {', '.join(options.connect)}: nothing listens there, or it refused the handshake "
            "(with transport/auth/usrpwd, this side's user and password must be a user:password line of the "
            "head's dictionary_file; with tls/, the certificates must match)")


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return re.sub(r" at /\S+:\d+\.?$", "", text)   # Zenoh appends its Rust source location
