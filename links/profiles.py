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
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from core.config import (
    FieldError,
    NonNegativeFloat,
    PositiveFloat,
    compose_with_lines,
    line_of,
    validate,
)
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


# ---- loading and validation (pydantic, ``core.config``: errors name file:line: field) ----------
_FORBID = ConfigDict(extra="forbid")
Probability = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False, strict=True)]


class _Burst(BaseModel):
    model_config = _FORBID

    p_good_to_bad: Probability
    p_bad_to_good: Probability
    loss_good: Probability = 0.0
    loss_bad: Probability = 1.0

    @model_validator(mode="after")
    def _moves(self) -> _Burst:
        if self.p_good_to_bad + self.p_bad_to_good <= 0.0:
            raise FieldError("p_bad_to_good", "p_good_to_bad + p_bad_to_good must be > 0")
        return self


class _Outage(BaseModel):
    model_config = _FORBID

    start_s: NonNegativeFloat
    duration_s: PositiveFloat


class DirectionFile(BaseModel):
    """One direction's mapping in a profile file (``both``, ``uplink``, ``downlink``)."""

    model_config = _FORBID

    latency_ms: NonNegativeFloat = 0.0
    jitter_ms: NonNegativeFloat = 0.0
    loss: Probability = 0.0
    burst: _Burst | None = None
    duplicate: Probability = 0.0
    reorder: Probability = 0.0
    reorder_delay_ms: NonNegativeFloat = 0.0
    bit_error_rate: Probability = 0.0
    #: null: unlimited
    bandwidth_bps: PositiveFloat | None = None
    bits_per_byte: Annotated[int, Field(ge=1, strict=True)] = 8
    frame_overhead_bytes: Annotated[int, Field(ge=0, strict=True)] = 0
    #: null: unbounded
    queue_frames: Annotated[int, Field(ge=1, strict=True)] | None = None
    outages: list[_Outage] = []

    @model_validator(mode="after")
    def _consistent(self) -> DirectionFile:
        if self.reorder > 0 and self.reorder_delay_ms <= 0:
            raise FieldError("reorder_delay_ms", "must be > 0 when reorder > 0")
        if self.queue_frames is not None and self.bandwidth_bps is None:
            raise FieldError("queue_frames", "a bounded queue needs a bandwidth_bps (frames "
                             "only queue behind a channel)")
        return self

    def to_profile(self) -> DirectionProfile:
        b = self.burst
        return DirectionProfile(
            latency_ms=self.latency_ms, jitter_ms=self.jitter_ms, loss=self.loss,
            burst=None if b is None else GilbertElliott(b.p_good_to_bad, b.p_bad_to_good,
                                                        b.loss_good, b.loss_bad),
            duplicate=self.duplicate, reorder=self.reorder,
            reorder_delay_ms=self.reorder_delay_ms, bit_error_rate=self.bit_error_rate,
            bandwidth_bps=self.bandwidth_bps, bits_per_byte=self.bits_per_byte,
            frame_overhead_bytes=self.frame_overhead_bytes, queue_frames=self.queue_frames,
            outages=tuple(sorted((Outage(o.start_s, o.duration_s) for o in self.outages),
                                 key=lambda o: o.start_s)))


class ProfileFile(BaseModel):
    """The top level of ``configs/links/*.yaml`` (the directions are merged, then validated)."""

    model_config = _FORBID

    name: Annotated[str, Field(min_length=1, strict=True)]
    description: Annotated[str, Field(strict=True)] = ""
    duplex: Literal["full", "half"] = "full"
    both: dict | None = None
    uplink: dict | None = None
    downlink: dict | None = None


def direction_from_dict(raw: dict, source: str = "<dict>", path: str = "direction",
                        lines=None) -> DirectionProfile:
    """Validate one direction's mapping; errors name ``path.field``."""
    return validate(DirectionFile, {} if raw is None else raw, source, lines, LinkProfileError,
                    "link direction", prefix=(path,)).to_profile()


def _merged_lines(lines, direction: str) -> dict:
    """``lines`` of a direction merged over ``both`` (a field inherited from ``both`` is
    reported at its line there)."""
    out = {(direction,) + k[1:]: v for k, v in lines.items() if k[:1] == ("both",)}
    out.update({k: v for k, v in lines.items() if k[:1] == (direction,)})
    return out


def profile_from_dict(raw: Any, source: str = "<dict>", lines=None) -> LinkProfile:
    """Validate a whole profile mapping (the YAML document); errors (``LinkProfileError``)
    name ``source:line: field: why``.  ``both`` is validated alone first, so that an error in
    the shared part names ``both.FIELD``; then each direction merged over it."""
    lines = lines or {}
    top = validate(ProfileFile, raw, source, lines, LinkProfileError, "link profile")
    both = top.both or {}
    direction_from_dict(both, source, "both", lines)
    dirs = {}
    for d in ("uplink", "downlink"):
        merged = {**both, **(getattr(top, d) or {})}
        dirs[d] = direction_from_dict(merged, source, d, _merged_lines(lines, d))
    up, down = dirs["uplink"], dirs["downlink"]
    if top.duplex == "half":
        if up.bandwidth_bps is None or up.bandwidth_bps != down.bandwidth_bps:
            raise LinkProfileError.at(source, "uplink.bandwidth_bps", "duplex half needs the "
                                      "same, finite bandwidth_bps in both directions (they "
                                      "share one channel)", line_of(("duplex",), lines))
        if (up.bits_per_byte, up.frame_overhead_bytes) != (down.bits_per_byte,
                                                           down.frame_overhead_bytes):
            raise LinkProfileError.at(source, "uplink.bits_per_byte", "duplex half needs the "
                                      "same bits_per_byte and frame_overhead_bytes in both "
                                      "directions", line_of(("duplex",), lines))
    return LinkProfile(name=top.name, description=top.description.strip(), duplex=top.duplex,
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
    shown = str(path.name if path.parent == PROFILE_DIR else path)
    try:
        text_in = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LinkProfileError(f"link profile {text!r}: cannot read {path}: "
                               f"{getattr(exc, 'strerror', None) or exc}",
                               field="profile") from None
    raw, lines = compose_with_lines(text_in, shown, LinkProfileError)
    return profile_from_dict(raw, source=shown, lines=lines)
