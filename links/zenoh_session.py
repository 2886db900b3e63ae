"""zenoh sessions with safe, embedded defaults, and the overrides a deployment needs.

zenoh's own defaults listen on every interface (``tcp/[::]:0``) and scout by UDP multicast.
Ours never do unless asked:

* ``mode: "peer"``, multicast scouting off, gossip off, ``scouting.delay`` 0 (no wait at open);
* ``listen`` and ``connect`` are explicit lists: a *role* picks them when the user gives none.
  - ``Role.PUBLISHER`` (the ground station) listens on ``tcp/127.0.0.1:7447``;
  - ``Role.MONITOR`` (``gcs monitor``) connects to ``tcp/127.0.0.1:7447`` and listens nowhere;
  - ``Role.ROUTER`` (``gcs zenoh-router``) is ``mode: "router"`` listening on the same endpoint.
  So a ground station and a monitor on one machine find each other without multicast, in either
  start order (a peer retries its ``connect`` endpoints every 0.1-0.5 s).
* Overrides, applied in this order over the defaults:
  1. ``config_file`` (zenoh's JSON5 config): deep-merged over the safe defaults, so a setting
     the file does not mention keeps its safe value;
  2. ``mode``;
  3. ``listen`` / ``connect`` endpoints (each replaces that list when given).
  The role's default endpoints apply only when neither the file nor the options name any
  ``listen`` or ``connect`` endpoint.
* A busy listen endpoint is an error (``ZenohEndpointBusyError``), never a silent fallback to
  another port, which a monitor could not find: pick another port (``--zenoh-listen
  tcp/127.0.0.1:7448``), an ephemeral one (``tcp/127.0.0.1:0``), or connect to whoever owns it.

Bad input (an unreadable or invalid config file, a malformed endpoint, an endpoint that cannot be
opened) raises ``ZenohConfigError`` naming the file or endpoint.
"""

from __future__ import annotations

import copy
import json
import logging
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, replace
from enum import Enum
from pathlib import Path

import json5
import zenoh

from links.errors import LinkConfigError

log = logging.getLogger(__name__)

DEFAULT_PORT = 7447
#: where a ground station listens and a monitor connects by default (loopback only)
DEFAULT_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_PORT}"
MODES = ("peer", "client", "router")


class ZenohConfigError(LinkConfigError):
    """A zenoh config file, endpoint or mode is invalid or cannot be used.

    ``path`` is the offending config file and ``endpoint`` the offending endpoint, when known.
    """

    def __init__(
        self, message: str, *, path: str | None = None, endpoint: str | None = None
    ) -> None:
        super().__init__(message, url=endpoint)
        self.path = path
        self.endpoint = endpoint


class ZenohEndpointBusyError(ZenohConfigError):
    """A listen endpoint's port is already in use (another ground station or a router?)."""


class Role(Enum):
    """Who opens the session: it picks the default endpoints."""

    PUBLISHER = "publisher"
    MONITOR = "monitor"
    ROUTER = "router"


@dataclass(frozen=True)
class ZenohOptions:
    """What the user asked for (CLI flags); ``resolve`` turns it into a zenoh config dict."""

    role: Role = Role.PUBLISHER
    config_file: Path | None = None
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    mode: str | None = None

    @classmethod
    def from_cli(
        cls,
        role: Role,
        *,
        config_file: str | Path | None = None,
        connect: Iterable[str] | None = None,
        listen: Iterable[str] | None = None,
        mode: str | None = None,
    ) -> ZenohOptions:
        return cls(
            role=role,
            config_file=None if config_file is None else Path(config_file),
            connect=tuple(connect or ()),
            listen=tuple(listen or ()),
            mode=mode,
        )

    def with_endpoints(
        self, *, listen: Iterable[str] | None = None, connect: Iterable[str] | None = None
    ) -> ZenohOptions:
        """A copy with the given endpoint lists replaced (None: keep)."""
        return replace(
            self,
            listen=self.listen if listen is None else tuple(listen),
            connect=self.connect if connect is None else tuple(connect),
        )


def safe_defaults() -> dict:
    """The embedded defaults: peer, no multicast, no gossip, no listener, no connection."""
    return {
        "mode": "peer",
        "listen": {"endpoints": []},
        "connect": {
            "endpoints": [],
            "retry": {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5},
        },
        "scouting": {
            "delay": 0,
            "multicast": {"enabled": False},
            "gossip": {"enabled": False},
        },
    }


def _deep_merge(base: dict, over: Mapping) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_config_file(path: str | Path) -> dict:
    """Parse a zenoh JSON5 config file into a dict (``ZenohConfigError`` naming it if bad)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ZenohConfigError(
            f"zenoh config file {str(p)!r}: cannot read ({exc.strerror or exc})", path=str(p)
        ) from exc
    try:
        data = json5.loads(text)
    except ValueError as exc:
        raise ZenohConfigError(
            f"zenoh config file {str(p)!r}: not valid JSON5 ({_first_line(exc)})", path=str(p)
        ) from exc
    if not isinstance(data, dict):
        raise ZenohConfigError(
            f"zenoh config file {str(p)!r}: top level must be an object, got "
            f"{type(data).__name__}",
            path=str(p),
        )
    return data


def check_endpoint(endpoint: str) -> str:
    """Validate an endpoint's syntax (``tcp/127.0.0.1:7447``) with zenoh's own parser."""
    if not isinstance(endpoint, str) or "/" not in endpoint:
        raise ZenohConfigError(
            f"zenoh endpoint {endpoint!r}: expected <protocol>/<address>, e.g. {DEFAULT_ENDPOINT}",
            endpoint=str(endpoint),
        )
    try:
        zenoh.Config().insert_json5("connect/endpoints", json.dumps([endpoint]))
    except zenoh.ZError as exc:
        raise ZenohConfigError(
            f"zenoh endpoint {endpoint!r}: invalid ({_zenoh_reason(exc)})", endpoint=endpoint
        ) from exc
    return endpoint


def _endpoints(cfg: Mapping, section: str) -> list:
    sec = cfg.get(section)
    if isinstance(sec, Mapping):
        eps = sec.get("endpoints")
        if isinstance(eps, list):
            return eps
        if isinstance(eps, Mapping):  # per-mode form {router: [...], peer: [...], client: [...]}
            return [e for v in eps.values() if isinstance(v, list) for e in v]
    return []


def resolve(options: ZenohOptions) -> dict:
    """The zenoh config dict for ``options`` (defaults <- file <- mode <- endpoints)."""
    cfg = safe_defaults()
    if options.role is Role.ROUTER:
        cfg["mode"] = "router"
    file_cfg: dict = {}
    if options.config_file is not None:
        file_cfg = load_config_file(options.config_file)
        cfg = _deep_merge(cfg, file_cfg)
    if options.mode is not None:
        if options.mode not in MODES:
            raise ZenohConfigError(
                f"zenoh mode {options.mode!r}: expected one of {', '.join(MODES)}"
            )
        cfg["mode"] = options.mode
    for ep in (*options.listen, *options.connect):
        check_endpoint(ep)
    if options.listen:
        cfg["listen"]["endpoints"] = list(options.listen)
    if options.connect:
        cfg["connect"]["endpoints"] = list(options.connect)
    user_named_endpoints = bool(
        options.listen or options.connect or _endpoints(file_cfg, "listen")
        or _endpoints(file_cfg, "connect")
    )
    if not user_named_endpoints:
        if options.role is Role.MONITOR:
            cfg["connect"]["endpoints"] = [DEFAULT_ENDPOINT]
        else:
            cfg["listen"]["endpoints"] = [DEFAULT_ENDPOINT]
    return cfg


def build_config(options: ZenohOptions) -> zenoh.Config:
    """A ``zenoh.Config`` for ``options``; zenoh validates every field."""
    return _to_zenoh(resolve(options), options)


def _to_zenoh(cfg: dict, options: ZenohOptions) -> zenoh.Config:
    try:
        return zenoh.Config.from_json5(json.dumps(cfg))
    except zenoh.ZError as exc:
        where = (
            f"zenoh config file {str(options.config_file)!r}"
            if options.config_file is not None
            else "zenoh config"
        )
        raise ZenohConfigError(
            f"{where}: rejected by zenoh ({_zenoh_reason(exc)})",
            path=None if options.config_file is None else str(options.config_file),
        ) from exc


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _zenoh_reason(exc: BaseException) -> str:
    """zenoh's messages carry multi-line source excerpts and ' at /path/file.rs:NN' tails."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    text = " ".join(ln for ln in lines if not ln.startswith(("|", "-->", "=")) and ln != "|")
    inner = text.find('msg: "')  # Json5Err(Message { msg: "...", location: ... })
    if inner >= 0:
        text = text[inner + 6:].split('"', 1)[0]
    for marker in (" at /", " at src/"):
        cut = text.find(marker)
        if cut > 0:
            text = text[:cut]
    return text.strip(" .") or type(exc).__name__


def open_session_raw(options: ZenohOptions) -> zenoh.Session:
    """Open (not as a context manager) a session; the caller must ``close()`` it."""
    cfg = resolve(options)
    config = _to_zenoh(cfg, options)
    listen = _endpoints(cfg, "listen")
    connect = _endpoints(cfg, "connect")
    try:
        session = zenoh.open(config)
    except zenoh.ZError as exc:
        reason = _zenoh_reason(exc)
        busy = next((ep for ep in listen if _port_of(ep) and _port_of(ep) in reason), None)
        if "in use" in reason.lower():
            ep = busy or (listen[0] if listen else None)
            raise ZenohEndpointBusyError(
                f"zenoh listen endpoint {ep!r} is already in use (another ground station or "
                f"router?): pass --zenoh-listen with another port (tcp/127.0.0.1:0 = any free) "
                f"or --zenoh-connect {ep}",
                endpoint=ep,
            ) from exc
        named = next((ep for ep in (*listen, *connect) if ep in reason), None)
        raise ZenohConfigError(
            f"cannot open zenoh session (mode {cfg.get('mode')}, listen {listen}, "
            f"connect {connect}): {reason}",
            endpoint=named,
        ) from exc
    log.debug("zenoh session %s open (mode %s, listen %s, connect %s)",
              session.zid(), cfg.get("mode"), listen, connect)
    return session


def _port_of(endpoint: str) -> str | None:
    tail = endpoint.split("#", 1)[0].split("?", 1)[0]
    if ":" in tail:
        port = tail.rsplit(":", 1)[1]
        return f":{port}" if port.isdigit() and port != "0" else None
    return None


@contextmanager
def open_session(options: ZenohOptions | None = None) -> Iterator[zenoh.Session]:
    """``with open_session(ZenohOptions(role=Role.MONITOR)) as session: ...`` (closed on exit)."""
    session = open_session_raw(options or ZenohOptions())
    try:
        yield session
    finally:
        session.close()



def free_loopback_endpoint() -> str:
    """``tcp/127.0.0.1:PORT`` with a port that was free a moment ago (tests, local demos)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"
