"""Many SITL vehicles stepped together: one batched plant call per on-board tick.

A ``Fleet`` holds N ``sitl_plant.vehicle.Vehicle`` firmwares of one model and one physics /
on-board rate.  Each tick runs every vehicle's ``before_physics()`` (supervision, on-board
controller -> motor volts, wind), then ONE ``sitl_plant.native.step_batch`` call over the
stacked states (N rows), then every vehicle's ``after_physics()`` (truth, sensors, telemetry).
``step_batch`` and the single-vehicle ``step_n`` share the same RK4 step, so a vehicle in a
fleet evolves exactly as it would alone (``tests/test_fleet.py`` checks that bit for bit).

The fleet owns time for its vehicles: advance it with ``step_until`` / ``advance``, never the
vehicles one by one.  Frames still go in and out per vehicle (``handle_frame`` / ``outgoing``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from sitl_plant import native
from sitl_plant.errors import PlantConfigError
from sitl_plant.vehicle import Vehicle


class Fleet:
    """N vehicles (distinct sysids) whose physics is stepped in one batch per tick."""

    def __init__(self, vehicles: Sequence[Vehicle]) -> None:
        self.vehicles = list(vehicles)
        if not self.vehicles:
            raise PlantConfigError("a fleet needs at least one vehicle", "vehicles")
        first = self.vehicles[0]
        sysids = [v.config.system_id for v in self.vehicles]
        if len(set(sysids)) != len(sysids):
            raise PlantConfigError(f"fleet system ids must be distinct, got {sysids}",
                                   "system_id")
        for v in self.vehicles[1:]:
            if v.model.name != first.model.name:
                raise PlantConfigError("a fleet's vehicles must share one plant model", "model")
            if v.substeps != first.substeps or v.physics_dt_s != first.physics_dt_s:
                raise PlantConfigError("a fleet's vehicles must share physics and on-board "
                                       "rates", "physics_rate_hz")
            if v.t_s != first.t_s:
                raise PlantConfigError("a fleet's vehicles must start at the same time", "t_s")
        self.tick_s = first.tick_s
        self.physics_dt_s = first.physics_dt_s
        self.substeps = first.substeps
        self._is_full = first.model.name == "full"
        n, width = len(self.vehicles), first.plant.x.shape[0]
        self._x = np.zeros((n, width))
        self._u = np.zeros((n, 4))
        self._w = np.zeros((n, 3))
        self._p = np.zeros((n, first.packed_params.shape[0]))
        self._by_sysid = dict(zip(sysids, self.vehicles, strict=True))
        self._first = first
        #: the packed parameter arrays copied into ``_p`` (the rows are refreshed on a change)
        self._packed: list[np.ndarray | None] = [None] * n
        #: the volts arrays copied into ``_u`` (the same array again: the row already holds it)
        self._volts: list[np.ndarray | None] = [None] * n
        self._ticks = 0
        # on numba's JIT the batch kernel's first call loads its machine code from the cache
        # (and the numba modules that code refers to, ~0.07 s): made here, with the set-up, on
        # copies of the batch and no step, rather than at the flight's first tick (the same
        # types, so the same overload; nothing of the fleet is touched); ahead of time
        # (sitl_plant.native) the call costs nothing
        native.step_batch(self._x.copy(), self._u.copy(), self._w.copy(), self._p.copy(),
                          self.physics_dt_s, 0, self._is_full)

    def __len__(self) -> int:
        return len(self.vehicles)

    def __iter__(self) -> Iterator[Vehicle]:
        return iter(self.vehicles)

    def __getitem__(self, i: int) -> Vehicle:
        return self.vehicles[i]

    def by_sysid(self, sysid: int) -> Vehicle:
        return self._by_sysid[sysid]

    @property
    def t_s(self) -> float:
        return self.vehicles[0].t_s

    @property
    def next_tick_end_s(self) -> float:
        v = self._first  # Vehicle.next_tick_end_s, read at every event of a flight
        return (v._ticks + 1) * v.tick_s

    def step_until(self, t_s: float) -> None:
        """Run whole on-board ticks (all vehicles) while they end at or before ``t_s``."""
        v, limit = self._first, t_s + 1e-9  # Vehicle.next_tick_end_s <= limit, inlined
        while (v._ticks + 1) * v.tick_s <= limit:
            self._tick()

    def advance(self, dt_s: float) -> None:
        self.step_until(self.t_s + dt_s)

    def _tick(self) -> None:
        x, u, w, p = self._x, self._u, self._w, self._p
        packed, held = self._packed, self._volts
        for i, v in enumerate(self.vehicles):
            volts, wind = v.before_physics()
            if volts is not held[i]:  # a held motor setpoint is the same array (never written)
                u[i] = volts
                held[i] = volts
            w[i] = wind
            x[i] = v.plant.x  # a VEH_* parameter set may have rebuilt the plant
            row = v.packed_params
            if row is not packed[i]:  # rebuilt with the plant (never written in place)
                p[i] = row
                packed[i] = row
        native.step_batch(x, u, w, p, self.physics_dt_s, self.substeps, self._is_full)
        dt = self.substeps * self.physics_dt_s
        for i, v in enumerate(self.vehicles):
            v.plant.x[:] = x[i]
            v.plant.t_s += dt
            v.after_physics()
