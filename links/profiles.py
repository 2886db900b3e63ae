"""Link profiles: frozen dataclasses loaded from ``configs/links/*.yaml``.

A :class:`LinkProfile` holds one :class:`DirectionProfile` per direction (``uplink`` is
gcs→vehicle, ``downlink`` vehicle→gcs).  Field names carry their units.  The YAML file has
``name``, ``description``, ``duplex`` (``full``: each direction has its own channel; ``half``:
both directions share one channel's airtime) and ``both`` / ``uplink`` / ``downlink`` mappings;
``both`` applies to each direction and ``uplink`` / ``downlink`` override it field by field.
The semantics of each field are in ``docs/LINKS.md`` and in :mod:`links.emulator`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from core.resources import config_path, resolve
from links.errors import LinkProfileError

PROFILE_DIR = config_path("links")
DEFAULT_PROFILE = "usb-radio-20ms"
DUPLEX_MODES = ("full", "half")


@dataclass(frozen=True)
class GilbertElliott:
    """Two-state burst-loss chain, stepped once per frame.

    In state good a frame is lost with ``loss_good``, in state bad with ``loss_bad``; after each
    frame the chain moves good→bad with ``p_good_to_bad`` and bad→good with ``p_bad_to_good``.
    """

    p_good_to_bad: float
    p_bad_to_good: float
    loss_good: float = 0.0
    loss_bad: float = 1.0

    @property
    def stationary_bad(self) -> float:
        """Long-run fraction of frames seen in state bad: p / (p + r)."""
        return self.p_good_to_bad / (self.p_good_to_bad + self.p_bad_to_good)

    @property
    def loss_rate(self) -> float:
        """Long-run loss probability of the chain alone."""
        pb = self.stationary_bad
        return (1.0 - pb) * self.loss_good + pb * self.loss_bad


@dataclass(frozen=True)
class Outage:
    """A window ``[start_s, start_s + duration_s)`` of link time in which nothing gets through."""

    start_s: float
    duration_s: float

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


@dataclass(frozen=True)
class DirectionProfile:
    """Impairments of one direction.  The defaults are an ideal link."""

    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    loss: float = 0.0
    burst: GilbertElliott | None = None
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_delay_ms: float = 0.0
    bit_error_rate: float = 0.0
    bandwidth_bps: float | None = None
    bits_per_byte: int = 8
    frame_overhead_bytes: int = 0
    queue_frames: int | None = None
    outages: tuple[Outage, ...] = ()

    def serialization_s(self, frame_bytes: int) -> float:
        """Time the channel is busy with a frame of ``frame_bytes`` (0 when unlimited)."""
        if self.bandwidth_bps is None:
            return 0.0
        return (frame_bytes + self.frame_overhead_bytes) * self.bits_per_byte / self.bandwidth_bps

    @property
    def bytes_per_s(self) -> float:
        """Channel capacity in frame bytes per second (inf when unlimited, overhead excluded)."""
        if self.bandwidth_bps is None:
            return math.inf
        return self.bandwidth_bps / self.bits_per_byte


@dataclass(frozen=True)
class LinkProfile:
    """Both directions of an emulated link."""

    name: str
    uplink: DirectionProfile = field(default_factory=DirectionProfile)
    downlink: DirectionProfile = field(default_factory=DirectionProfile)
    duplex: str = "full"
    description: str = ""

    def with_outage_start(self, start_s: float) -> LinkProfile:
        """The same profile with its outages moved so that the earliest starts at ``start_s``."""
        if start_s < 0:
            raise LinkProfileError(f"link profile {self.name}: outage start must be >= 0 s, "
                                   f"got {start_s}", field="outages.start_s")
        starts = [o.start_s for o in self.uplink.outages + self.downlink.outages]
        if not starts:
            raise LinkProfileError(f"link profile {self.name} has no outages to move",
                                   field="outages")
        shift = start_s - min(starts)

        def moved(d: DirectionProfile) -> DirectionProfile:
            return dataclasses.replace(d, outages=tuple(
                Outage(o.start_s + shift, o.duration_s) for o in d.outages))

        return dataclasses.replace(self, uplink=moved(self.uplink), downlink=moved(self.downlink))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return dataclasses.asdict(self)


# ---- loading and validation ---------------------------------------------------------------------
_PROB_FIELDS = ("loss", "duplicate", "reorder", "bit_error_rate")
_NONNEG_FIELDS = ("latency_ms", "jitter_ms", "reorder_delay_ms")


def _err(source: str, path: str, why: str) -> LinkProfileError:
    return LinkProfileError(f"link profile {source}: field {path}: {why}", field=path)


def _number(source: str, path: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _err(source, path, f"expected a finite number, got {value!r}")
    return float(value)


def _integer(source: str, path: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _err(source, path, f"expected an integer, got {value!r}")
    return value


def _probability(source: str, path: str, value: Any) -> float:
    p = _number(source, path, value)
    if not 0.0 <= p <= 1.0:
        raise _err(source, path, f"must be in [0, 1], got {p}")
    return p


def _mapping(source: str, path: str, value: Any) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _err(source, path, f"expected a mapping, got {type(value).__name__}")
    return value


def _burst(source: str, path: str, raw: Any) -> GilbertElliott | None:
    if raw is None:
        return None
    raw = _mapping(source, path, raw)
    known = {f.name for f in dataclasses.fields(GilbertElliott)}
    for key in raw:
        if key not in known:
            raise _err(source, f"{path}.{key}",
                       f"unknown field (known: {', '.join(sorted(known))})")
    for key in ("p_good_to_bad", "p_bad_to_good"):
        if key not in raw:
            raise _err(source, f"{path}.{key}", "required")
    vals = {k: _probability(source, f"{path}.{k}", v) for k, v in raw.items()}
    if vals["p_good_to_bad"] + vals["p_bad_to_good"] <= 0.0:
        raise _err(source, f"{path}.p_bad_to_good", "p_good_to_bad + p_bad_to_good must be > 0")
    return GilbertElliott(**vals)


def _outages(source: str, path: str, raw: Any) -> tuple[Outage, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise _err(source, path, "expected a list of {start_s, duration_s}")
    out = []
    for i, item in enumerate(raw):
        item = _mapping(source, f"{path}[{i}]", item)
        for key in item:
            if key not in ("start_s", "duration_s"):
                raise _err(source, f"{path}[{i}].{key}",
                           "unknown field (known: duration_s, start_s)")
        for key in ("start_s", "duration_s"):
            if key not in item:
                raise _err(source, f"{path}[{i}].{key}", "required")
        start = _number(source, f"{path}[{i}].start_s", item["start_s"])
        duration = _number(source, f"{path}[{i}].duration_s", item["duration_s"])
        if start < 0:
            raise _err(source, f"{path}[{i}].start_s", f"must be >= 0, got {start}")
        if duration <= 0:
            raise _err(source, f"{path}[{i}].duration_s", f"must be > 0, got {duration}")
        out.append(Outage(start, duration))
    return tuple(sorted(out, key=lambda o: o.start_s))


def direction_from_dict(raw: dict, source: str = "<dict>", path: str = "direction"
                        ) -> DirectionProfile:
    """Validate one direction's mapping; errors name ``path.field``."""
    raw = _mapping(source, path, raw)
    known = {f.name for f in dataclasses.fields(DirectionProfile)}
    for key in raw:
        if key not in known:
            raise _err(source, f"{path}.{key}",
                       f"unknown field (known: {', '.join(sorted(known))})")
    kw: dict[str, Any] = {}
    for key, value in raw.items():
        p = f"{path}.{key}"
        if key in _PROB_FIELDS:
            kw[key] = _probability(source, p, value)
        elif key in _NONNEG_FIELDS:
            v = _number(source, p, value)
            if v < 0:
                raise _err(source, p, f"must be >= 0, got {v}")
            kw[key] = v
        elif key == "bandwidth_bps":
            if value is not None:
                v = _number(source, p, value)
                if v <= 0:
                    raise _err(source, p, f"must be > 0 (or null for unlimited), got {v}")
                kw[key] = v
        elif key == "queue_frames":
            if value is not None:
                v = _integer(source, p, value)
                if v < 1:
                    raise _err(source, p, f"must be >= 1 (or null for unbounded), got {v}")
                kw[key] = v
        elif key == "bits_per_byte":
            v = _integer(source, p, value)
            if v < 1:
                raise _err(source, p, f"must be >= 1, got {v}")
            kw[key] = v
        elif key == "frame_overhead_bytes":
            v = _integer(source, p, value)
            if v < 0:
                raise _err(source, p, f"must be >= 0, got {v}")
            kw[key] = v
        elif key == "burst":
            kw[key] = _burst(source, p, value)
        elif key == "outages":
            kw[key] = _outages(source, p, value)
    d = DirectionProfile(**kw)
    if d.reorder > 0 and d.reorder_delay_ms <= 0:
        raise _err(source, f"{path}.reorder_delay_ms", "must be > 0 when reorder > 0")
    if d.queue_frames is not None and d.bandwidth_bps is None:
        raise _err(source, f"{path}.queue_frames",
                   "a bounded queue needs a bandwidth_bps (frames only queue behind a channel)")
    return d


def profile_from_dict(raw: Any, source: str = "<dict>") -> LinkProfile:
    """Validate a whole profile mapping (the YAML document)."""
    raw = _mapping(source, "<top>", raw)
    known = {"name", "description", "duplex", "both", "uplink", "downlink"}
    for key in raw:
        if key not in known:
            raise _err(source, key, f"unknown field (known: {', '.join(sorted(known))})")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise _err(source, "name", f"expected a non-empty string, got {name!r}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise _err(source, "description", "expected a string")
    duplex = raw.get("duplex", "full")
    if duplex not in DUPLEX_MODES:
        raise _err(source, "duplex", f"expected one of {', '.join(DUPLEX_MODES)}, got {duplex!r}")
    both = _mapping(source, "both", raw.get("both"))
    direction_from_dict(both, source, "both")  # errors in the shared part name "both.FIELD"
    dirs = {}
    for d in ("uplink", "downlink"):
        merged = {**both, **_mapping(source, d, raw.get(d))}
        dirs[d] = direction_from_dict(merged, source, d)
    up, down = dirs["uplink"], dirs["downlink"]
    if duplex == "half":
        if up.bandwidth_bps is None or up.bandwidth_bps != down.bandwidth_bps:
            raise _err(source, "uplink.bandwidth_bps", "duplex half needs the same, finite "
                       "bandwidth_bps in both directions (they share one channel)")
        if (up.bits_per_byte, up.frame_overhead_bytes) != (down.bits_per_byte,
                                                           down.frame_overhead_bytes):
            raise _err(source, "uplink.bits_per_byte", "duplex half needs the same bits_per_byte "
                       "and frame_overhead_bytes in both directions")
    return LinkProfile(name=name, description=description.strip(), duplex=duplex,
                       uplink=up, downlink=down)


def list_profiles() -> list[str]:
    """Names of the profiles in ``configs/links/``."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def load_profile(name_or_path: str | Path = DEFAULT_PROFILE) -> LinkProfile:
    """Load a profile by name (a file in ``configs/links/``) or from a YAML path."""
    text = str(name_or_path)
    path = resolve(text)
    if not (text.endswith((".yaml", ".yml")) or path.is_file()):
        path = PROFILE_DIR / f"{text}.yaml"
        if not path.is_file():
            raise LinkProfileError(f"unknown link profile {text!r} (available: "
                                   f"{', '.join(list_profiles())})", field="profile")
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise LinkProfileError(f"link profile {text!r}: cannot read {path}: "
                               f"{exc.strerror or exc}", field="profile") from None
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "invalid YAML"
        raise LinkProfileError(f"link profile {path}: invalid YAML: {first}",
                               field="profile") from None
    return profile_from_dict(raw, source=str(path.name if path.parent == PROFILE_DIR else path))
