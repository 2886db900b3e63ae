"""Flying: the options (``options``), their composition into parts (``compose``), the frame
sources (``sources``: embedded world, sockets), the one loop (``loop``), the ways to fly
(``run``), swarms (``swarm``) and the fleet process (``fleet``).

``from gcs.flight import FlyOptions, fly`` is the library's entry point (what ``gcs fly``
calls).  The names below are looked up lazily (PEP 562), so importing a light submodule such
as ``gcs.flight.options`` does not load the plant, the links or the controllers.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "FlyOptions": "gcs.flight.options",
    "PlotMode": "gcs.flight.options",
    "FlightResult": "gcs.flight.run",
    "fly": "gcs.flight.run",
    "fly_connected": "gcs.flight.run",
    "fly_embedded": "gcs.flight.run",
    "fly_remote": "gcs.flight.run",
    "fly_swarm": "gcs.flight.run",
    "fly_swarm_process": "gcs.flight.run",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'gcs.flight' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
