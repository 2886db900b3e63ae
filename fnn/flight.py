"""The fuzzy-neural flight controller as the ground station flies it (``--controller fnn`` /
``fnn-static``), and as an on-board attitude controller for the SITL vehicle (``FnnOnboard``).

* :func:`make_fnn_controller` -- ``fnn.hierarchy.FnnHierarchy`` on the trained networks of a
  weights file (default ``configs/fnn/default_controller.npz``; ``gcs train`` writes new ones),
  with the Table 7-1 on-line adaptation (``fnn.adaptation``) when ``adapt`` is true.
* ``controller.save_adapted(path)`` writes the weights file again with the adapted integral
  input weights (``adapt__integral_weights``); a flight started from that file
  (``--controller-file``) starts from them.
* A missing or malformed file raises :class:`WeightsFileError` (a bad-input error: one line,
  exit 2 through the CLI).

Pure numpy at run time: nothing here imports torch.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from core.errors import BadInput
from core.estimate import StateEstimate
from core.modes import ControllerName, ControlMode
from core.resources import config_path
from core.setpoints import AttitudeTarget, MotorTarget, PositionTarget, Target
from core.vehicle import VehicleParams
from fnn.adaptation import AdaptationConfig, FuzzyAdaptation
from fnn.hierarchy import (
    AnfisGroup,
    FnnHierarchy,
    HierarchyConfig,
    HierarchyConfigError,
    NetworkBank,
    TeacherLaws,
    load_config,
)
from fnn.loops import GROUPS, LOOPS, ONBOARD_GROUP, ONBOARD_LOOPS

log = logging.getLogger(__name__)

DEFAULT_WEIGHTS = config_path("fnn", "default_controller.npz")
#: the networks imitating the linear teacher (``gcs train --imitation``): the closed-loop
#: training's start, the default until session 5 (the ablation's ``fnn-imitation`` rows)
IMITATION_WEIGHTS = config_path("fnn", "imitation_controller.npz")
WEIGHTS_FORMAT = "fnn-gcs/fnn-hierarchy-v1"
ADAPTED_KEY = "adapt__integral_weights"
#: a closed-loop-trained weights file keeps the surfaces its networks realise: (7 loops, 6)
SURFACE_KEY = "tuned__surfaces"
SURFACE_FIELDS = ("kp", "kd", "ki", "out_max", "kp_shape", "kd_shape")


class WeightsFileError(BadInput):
    """A controller weights file is missing, of another format or inconsistent."""


def default_weights_available() -> bool:
    """True when the shipped trained controller can be loaded."""
    try:
        load_weights(DEFAULT_WEIGHTS)
    except WeightsFileError:
        return False
    return True


def load_weights(path: str | Path) -> tuple[dict[str, AnfisGroup], np.ndarray | None]:
    """The three network groups (and the on-board attitude group ``onboard_rotation`` when
    the file has it) and the adapted integral weights (None if not saved)."""
    p = Path(path)
    if not p.is_file():
        raise WeightsFileError(f"--controller-file: weights file not found: {p}")
    try:
        with np.load(p, allow_pickle=False) as data:
            fmt = str(data["format"]) if "format" in data.files else "?"
            if fmt != WEIGHTS_FORMAT:
                raise WeightsFileError(f"{p}: format {fmt!r}, expected {WEIGHTS_FORMAT!r}")
            groups = {g: AnfisGroup.from_arrays(data, g) for g in GROUPS}
            if f"{ONBOARD_GROUP}__centres" in data.files:
                groups[ONBOARD_GROUP] = AnfisGroup.from_arrays(data, ONBOARD_GROUP)
            adapted = np.array(data[ADAPTED_KEY], float) if ADAPTED_KEY in data.files else None
    except WeightsFileError:
        raise
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise WeightsFileError(f"{p}: not a controller weights file "
                               f"({type(exc).__name__}: {exc})".splitlines()[0]) from None
    sizes = {g: len(LOOPS[sl]) for g, sl in GROUPS.items()}
    sizes[ONBOARD_GROUP] = len(ONBOARD_LOOPS)
    for g, grp in groups.items():
        k = sizes[g]
        n_rules = grp.rule_index.shape[0]
        ok = (grp.centres.shape[0] == k and grp.centres.shape[1] == 3
              and grp.sigmas.shape == grp.centres.shape and grp.consequents.shape == (k, n_rules, 4)
              and grp.output_range.shape == (k, 2) and grp.input_scale.shape == (k, 3)
              and grp.rule_index.ndim == 2 and grp.rule_index.shape[1] == 3
              and grp.rule_index.min() >= 0 and grp.rule_index.max() < grp.centres.shape[2])
        arrays = (grp.centres, grp.sigmas, grp.consequents, grp.output_range, grp.input_scale)
        if not ok:
            raise WeightsFileError(f"{p}: network group {g!r} has inconsistent shapes")
        if not all(np.isfinite(a).all() for a in arrays) or (grp.sigmas <= 0).any() \
                or (grp.input_scale <= 0).any():
            raise WeightsFileError(f"{p}: network group {g!r} holds non-finite or "
                                   "non-positive widths/scales")
    if adapted is not None and (adapted.shape != (len(LOOPS),) or not np.isfinite(adapted).all()):
        raise WeightsFileError(f"{p}: {ADAPTED_KEY} must be {len(LOOPS)} finite numbers")
    return groups, adapted


def _save(groups: dict[str, AnfisGroup], path: Path, adapted: np.ndarray | None) -> Path:
    from fnn.train import save_weights  # numpy only (torch is imported lazily in fnn.train)

    extra = {} if adapted is None else {ADAPTED_KEY: adapted}
    return save_weights(groups, path, extra)


class FnnFlightController(FnnHierarchy):
    """``FnnHierarchy`` on trained networks, with ``save_adapted``."""

    def __init__(self, groups, config: HierarchyConfig, params: VehicleParams,
                 mode: ControlMode | str, adapter: FuzzyAdaptation | None, name: str) -> None:
        self.groups = groups
        super().__init__(NetworkBank(groups), config, params, mode, adapter, name)

    def save_adapted(self, path: str | Path) -> Path:
        """Write the networks with the present integral input weights (npz)."""
        return _save(self.groups, Path(path), self.integral_weights.copy())


def make_fnn_controller(model, params: VehicleParams,
                        mode: ControlMode | str = ControlMode.OFFBOARD_MOTORS,
                        adapt: bool = True, weights_file: str | Path | None = None,
                        config: HierarchyConfig | None = None) -> FnnFlightController:
    """The ground station's fuzzy-neural controller (``core.protocols.Controller``), for
    ``params`` as flown in ``model`` (``VehicleParams.for_plant``; ``model=None``: ``params``
    as they are)."""
    if model is not None:
        params = params.for_plant(model)
    cfg = config if config is not None else load_config()
    groups, adapted = load_weights(weights_file if weights_file is not None else DEFAULT_WEIGHTS)
    adapter = None
    if adapt:
        try:
            acfg = AdaptationConfig.from_dict(cfg.adaptation)  # checked again: a dict
        except (TypeError, ValueError) as exc:
            raise WeightsFileError(f"adaptation config: {exc}") from None
        adapter = FuzzyAdaptation(acfg, len(LOOPS), initial=adapted)
    ctrl = FnnFlightController(groups, cfg, params, mode, adapter=adapter,
                               name=ControllerName.FNN if adapt else ControllerName.FNN_STATIC)
    if not adapt and adapted is not None:
        # a static flight from an adapted file flies with the adapted weights, frozen
        ctrl.base_integral_weights = np.clip(adapted, 0.0, None)
        ctrl.reset()
    return ctrl


def surfaces_from_file(path: str | Path, base: HierarchyConfig) -> HierarchyConfig | None:
    """The surfaces a closed-loop-trained weights file's networks realise (``base`` with the
    tuned numbers); None for a file without them (imitation)."""
    from dataclasses import replace

    with np.load(path, allow_pickle=False) as data:
        if SURFACE_KEY not in data.files:
            return None
        surf = np.asarray(data[SURFACE_KEY], float)
    loops = {n: replace(base.loops[n], **dict(zip(SURFACE_FIELDS, map(float, surf[i]),
                                                 strict=True)))
             for i, n in enumerate(LOOPS)}
    return replace(base, loops=loops)


def shipped_surfaces(weights_file: str | Path | None = None,
                     config: HierarchyConfig | None = None) -> HierarchyConfig:
    """The laws a weights file's ground networks realise: the closed-loop-tuned surfaces it
    keeps (``fnn.tuning.SURFACE_KEY``), else (an imitation file) the config's teacher."""
    cfg = config if config is not None else load_config()
    path = weights_file if weights_file is not None else DEFAULT_WEIGHTS
    got = surfaces_from_file(path, cfg)
    return cfg if got is None else got


def make_teacher_controller(model, params: VehicleParams,
                            mode: ControlMode | str = ControlMode.OFFBOARD_MOTORS,
                            config: HierarchyConfig | None = None) -> FnnHierarchy:
    """``--controller teacher``: the hierarchy on the teacher's saturated PID laws
    (``fnn.hierarchy.TeacherLaws``, the imitation target of the networks) flown directly, no
    networks, no adaptation (the ablation's reference for what the networks add)."""
    if model is not None:
        params = params.for_plant(model)
    cfg = config if config is not None else load_config()
    return FnnHierarchy(TeacherLaws(cfg), cfg, params, mode, adapter=None,
                        name=ControllerName.TEACHER)


class FnnOnboard:
    """The fuzzy-neural attitude controller on board the SITL vehicle
    (``core.protocols.OnboardController``, called at >= 250 Hz).

    An ``AttitudeTarget`` goes through the on-board roll / pitch / yaw networks (group
    ``onboard_rotation``, trained on the config's ``onboard:`` teacher: a loop for the
    vehicle's rate, three times as fast as the ground's, which is sized for 50 Hz across the
    link) and the mixer (throttle from the target's collective); a ``PositionTarget`` runs the
    whole hierarchy with those attitude networks; a ``MotorTarget`` passes through (clipped).
    Rotor speeds are measured on board, so the lead uses them.  A weights file without the
    on-board group (written before it existed) is refused: retrain."""

    name = "fnn-onboard"

    def __init__(self, model, params: VehicleParams, weights_file: str | Path | None = None,
                 config: HierarchyConfig | None = None) -> None:
        """``params`` as flown in ``model`` (``VehicleParams.for_plant``; None: as they are)."""
        cfg = config if config is not None else load_config()
        path = weights_file if weights_file is not None else DEFAULT_WEIGHTS
        groups, _ = load_weights(path)
        if ONBOARD_GROUP not in groups:
            raise WeightsFileError(f"{path}: no on-board attitude networks ({ONBOARD_GROUP}); "
                                   "retrain with `gcs train`")
        try:
            cfg = cfg.onboard_config()
        except HierarchyConfigError as exc:
            raise WeightsFileError(str(exc)) from None
        onboard = dict(groups, rotation=groups[ONBOARD_GROUP])
        if model is not None:
            params = params.for_plant(model)
        self.params = params
        self.hierarchy = FnnHierarchy(NetworkBank(onboard), cfg, params,
                                      ControlMode.OFFBOARD_MOTORS, name=self.name)

    def reset(self) -> None:
        self.hierarchy.reset()

    def update(self, t_s: float, estimate: StateEstimate, target: Target) -> np.ndarray:
        h = self.hierarchy
        if isinstance(target, MotorTarget):
            return h.motor_passthrough(t_s, target.volts)
        if isinstance(target, AttitudeTarget):
            return h.attitude_step(t_s, estimate, target)
        if isinstance(target, PositionTarget):
            return h.update(t_s, estimate, target)
        raise TypeError(f"unknown target {type(target).__name__}")


__all__ = ["DEFAULT_WEIGHTS", "IMITATION_WEIGHTS", "FnnFlightController", "FnnOnboard",
           "WeightsFileError",
           "default_weights_available", "load_weights", "make_fnn_controller",
           "make_teacher_controller", "shipped_surfaces", "surfaces_from_file",
           "SURFACE_FIELDS", "SURFACE_KEY"]
