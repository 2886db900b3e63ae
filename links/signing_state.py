"""MAVLink signing timestamps kept across restarts, in a small JSON file (as PX4 keeps its
signing timestamp on the SD card).

``SigningState(path)`` holds, per stream ``(link_id, sysid, compid)``, a *ceiling*: a timestamp
at least as large as every timestamp accepted on that stream.  ``note`` is called for every
accepted frame; when a timestamp passes its ceiling, the file is rewritten (atomically: a
temporary file and ``os.replace``) with ceiling = timestamp + ``MARGIN_TICKS`` (1 s).  So the file
is written at most once a second per stream, and after a restart ``load`` gives every stream a
last timestamp no frame sent before the restart exceeds: a captured frame replayed later is
refused.  (The cost: for up to one second after a quick restart the legitimate sender's frames
are refused too, until its clock passes the ceiling.)  Our own signing timestamp is kept the
same way.  An unreadable or malformed file is an error (``SigningStateError``), never silently
ignored: that would reopen the replay window.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from links.errors import LinkConfigError

#: 1 s in signing ticks (10 us)
MARGIN_TICKS = 100_000
_VERSION = 1

Stream = tuple[int, int, int]


class SigningStateError(LinkConfigError):
    """The signing state file cannot be read, parsed or written."""


class SigningState:
    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._ceiling: dict[Stream, int] = {}
        self._own_ceiling = 0
        self.writes = 0

    def load(self) -> tuple[int, dict[Stream, int]]:
        """(own timestamp, {stream: last timestamp}) from the file; (0, {}) if it does not
        exist yet."""
        if not self.path.exists():
            return 0, {}
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            if data.get("version") != _VERSION:
                raise ValueError(f"version {data.get('version')!r}")
            own = int(data["own"])
            streams = {}
            for link_id, sysid, compid, ts in data["streams"]:
                key = (int(link_id), int(sysid), int(compid))
                if not all(0 <= k <= 255 for k in key) or not 0 <= int(ts) < 2**48:
                    raise ValueError("stream out of range")
                streams[key] = int(ts)
            if not 0 <= own < 2**48:
                raise ValueError("own timestamp out of range")
        except (OSError, UnicodeDecodeError, ValueError, TypeError, KeyError) as exc:
            raise SigningStateError(f"signing state {self.path}: unreadable ({exc})",
                                    field="signing_state") from None
        self._ceiling = dict(streams)
        self._own_ceiling = own
        return own, streams

    def note(self, stream: Stream, timestamp: int, own: int) -> None:
        """An accepted frame's timestamp (and our own signing time after it)."""
        if timestamp <= self._ceiling.get(stream, -1) and own <= self._own_ceiling:
            return
        self._ceiling[stream] = max(self._ceiling.get(stream, 0), timestamp + MARGIN_TICKS)
        self._own_ceiling = max(self._own_ceiling, own + MARGIN_TICKS)
        self.save()

    def save(self) -> None:
        data = {"version": _VERSION, "own": self._own_ceiling,
                "streams": [[*k, v] for k, v in sorted(self._ceiling.items())]}
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            tmp.write_text(json.dumps(data), encoding="utf-8")
            os.replace(tmp, self.path)
        except OSError as exc:
            raise SigningStateError(f"signing state {self.path}: cannot write "
                                    f"({exc.strerror or exc})", field="signing_state") from None
        self.writes += 1

    def check_writable(self) -> None:
        """Raise ``SigningStateError`` now if the file cannot be written (before any work)."""
        if not self.path.exists():
            self.save()
            return
        if not os.access(self.path, os.W_OK) or not os.access(self.path.parent, os.W_OK):
            raise SigningStateError(f"signing state {self.path}: not writable",
                                    field="signing_state")
