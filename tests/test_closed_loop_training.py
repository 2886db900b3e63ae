"""Issue 11: fairness (controllers get the nominal vehicle), the scenario distribution, the
closed-loop tuner's pieces (margins constraint, 7-term networks, compiled vs Python paths) and
quick training lowering the cost on held-out scenarios."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.vehicle import load_vehicle
from fnn.hierarchy import FnnHierarchy, NetworkBank, load_config, loop_law_output
from fnn.loops import GROUPS, LOOPS
from fnn.scenarios import (
    ScenarioSpecError,
    draw_scenarios,
    load_scenario_spec,
    training_scenarios,
)
from fnn.scenarios import test_missions as drawn_test_missions
from fnn.tuning import (
    MIN_PHASE_MARGIN_DEG,
    FnnParametrisation,
    NetworkFitter,
    PidParametrisation,
    centred_ranks,
    fit_networks,
    min_margin,
    pid_margins,
)
from gcs.flight.options import FlyOptions
from gcs.flight.run import fly


# ---- scenarios ---------------------------------------------------------------------------------
def test_that_the_scenario_pool_is_fixed_by_its_seed_and_validates_as_missions():
    from gcs.ground.mission import mission_from_data

    spec = load_scenario_spec()
    a, b = training_scenarios(spec), training_scenarios(spec)
    assert [s.mission for s in a] == [s.mission for s in b]
    assert len(a) == spec.count
    for s in a:
        m = mission_from_data(s.mission)
        leg = m.legs()[0]
        assert spec.leg_speed_mps[0] <= leg.speed_mps <= spec.leg_speed_mps[1]
        w = np.asarray(m.wind.events[0].steady_ned_mps)
        assert np.hypot(w[0], w[1]) <= spec.steady_wind_mps[1] + 1e-3
        assert spec.round_trip_latency_ms[0] <= s.latency_ms <= spec.round_trip_latency_ms[1]
        assert spec.mass_scale[0] <= s.mass_scale <= spec.mass_scale[1]
        assert min(s.motor_thrust_factor) >= spec.weak_motor_factor[0]
    other = draw_scenarios(spec, np.random.default_rng(spec.seed + 1))
    assert [s.mission for s in other] != [s.mission for s in a]


def test_that_the_shipped_test_missions_are_the_test_seeds_draws_and_not_the_training_pool():
    from gcs.ground.mission import load_mission, mission_from_data

    spec = load_scenario_spec()
    assert spec.test_seed != spec.seed
    for m in drawn_test_missions(spec):
        assert load_mission(m["name"]) == mission_from_data(m)
    train_legs = {tuple(s.mission["waypoints"][0]["ned_m"]) for s in training_scenarios(spec)}
    assert not train_legs & {tuple(m["waypoints"][0]["ned_m"]) for m in drawn_test_missions(spec)}


def test_that_a_bad_scenario_spec_is_one_line_naming_the_field(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("seed: 0\nmass_scale: [1.3, 0.8]\n")
    with pytest.raises(ScenarioSpecError, match="mass_scale"):
        load_scenario_spec(p)


# ---- fairness ----------------------------------------------------------------------------------
class _Recorder:
    """Wraps a controller; records what it was given and what it answered."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.calls: list = []

    def update(self, t_s, estimate, target):
        import copy

        given = (copy.deepcopy(estimate), copy.deepcopy(target))  # before anything reuses them
        cmd = self.inner.update(t_s, estimate, target)
        self.calls.append((t_s, *given, copy.deepcopy(cmd)))
        return cmd

    def reset(self) -> None:
        self.calls.append(None)  # the station resets its controller at take-off
        self.inner.reset()

    def __getattr__(self, name):
        return getattr(self.inner, name)


@pytest.mark.parametrize("controller", ["pid", "fnn-static"])
def test_that_a_controller_does_not_change_with_mass_scale(controller):
    """The first 50 commands of a hover with and without --mass-scale: the controllers get the
    same nominal vehicle, and fed the mass-scaled flight's estimates a controller of the
    nominal flight answers with exactly the mass-scaled flight's commands."""
    from gcs.flight.compose import make_controller

    made: dict = {}

    def factory_for(key):
        def factory(model, nominal, mode):
            made[key] = (_Recorder(make_controller(controller, model, nominal, mode)), nominal)
            return made[key][0]
        return factory

    for key, scale in (("nominal", 1.0), ("heavy", 1.3)):
        fly(FlyOptions(mission="thesis-no-wind", controller=controller, write_records=False,
                       mass_scale=scale, controller_factory=factory_for(key),
                       stop_after_s=3.0))
    (rec_n, p_n), (rec_h, p_h) = made["nominal"], made["heavy"]
    assert p_n == p_h  # the controllers were told the same vehicle
    assert len(rec_h.calls) >= 80
    from sitl_plant.plant import make_model

    fresh = make_controller(controller, make_model("full", thesis_drag=True), p_n,
                            "offboard-motors")
    start = rec_h.calls.index(None)  # the first 50 commands after take-off begins
    assert rec_n.calls.index(None) == start
    fresh.reset()
    for call in rec_h.calls[start + 1:start + 51]:
        if call is None:
            fresh.reset()
            continue
        t, est, target, cmd = call
        again = fresh.update(t, est, target)
        if hasattr(cmd, "quaternion"):
            np.testing.assert_array_equal(again.quaternion, cmd.quaternion)
        else:
            np.testing.assert_array_equal(np.asarray(again), np.asarray(cmd))
    # the flights differ (the plant is heavier), so the estimates do
    last_n, last_h = rec_n.calls[start + 50], rec_h.calls[start + 50]
    assert not np.allclose(last_n[1].position_ned_m, last_h[1].position_ned_m)


def test_that_gcs_fly_takes_mass_scale_and_motor_factor_and_refuses_bad_ones(capsys, tmp_path):
    import json
    from pathlib import Path

    from gcs.cli import main

    short = str(Path(__file__).parent / "data" / "short-hop.yaml")
    for bad in (["--motor-factor", "1,1,1"], ["--motor-factor", "1,1,1,x"],
                ["--mass-scale", "0"]):
        code = main(["fly", short, *bad, "--json", "--no-zenoh", "--out", str(tmp_path / "n")])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, (bad, err)
        assert bad[0].lstrip("-").replace("-", "_")[:4] in err.replace("-", "_")
    assert not (tmp_path / "n").exists()
    code = main(["fly", short, "--mass-scale", "1.2", "--motor-factor", "0.9,1,1,1", "--json",
                 "--no-zenoh", "--out", str(tmp_path / "r")])
    assert code == 0
    m = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert m["completed"]


# ---- the tuner's pieces ------------------------------------------------------------------------
def test_that_the_shipped_pid_tuned_meets_the_margin_constraint():
    from fnn.pid import DEFAULT_TUNED_PID_CONFIG, load_pid_config

    m = pid_margins(load_pid_config(DEFAULT_TUNED_PID_CONFIG), load_vehicle())
    assert min_margin(m) >= MIN_PHASE_MARGIN_DEG


def test_that_the_shipped_fnn_meets_the_margin_constraint_and_the_teacher_does_not():
    """The shipped (closed-loop-trained) networks meet the constraint, static and over the
    adaptation's box; the teacher, and the networks imitating it, do not (docs/RESULTS.md)."""
    from gcs.studies.ablation import controller_margins

    m = controller_margins()
    for row in ("fnn", "fnn-static", "pid-tuned"):
        assert min_margin(m[row]) >= MIN_PHASE_MARGIN_DEG, row
    for row in ("teacher", "fnn-imitation", "fnn-imitation-static"):
        assert min_margin(m[row]) < MIN_PHASE_MARGIN_DEG, row


def test_that_the_linear_margins_see_the_pid_parametrisation_start_as_the_shipped_pid():
    from fnn.pid import load_pid_config

    cfg = load_pid_config()
    par = PidParametrisation(cfg)
    got = par.design(np.zeros(par.dim))
    assert got.offboard_motors == cfg.offboard_motors
    assert got.offboard_attitude.position == cfg.offboard_motors.position


def test_that_the_7_term_networks_realise_a_nonlinear_surface():
    """Least-squares consequents on 7 x 7 x 7 rules reproduce a surface with error-dependent
    gains (kp_shape) within 3 % of the output range (median 0.5 %), and differ from its
    linear part."""
    cfg = load_config()
    par = FnnParametrisation(cfg)
    u = np.zeros(par.dim)
    u[[i for i, p in enumerate(par.params) if p.name == "north/east.kp_shape"][0]] = 4.0
    shaped = par.design(u)
    assert shaped.loops["north"].kp_shape == pytest.approx(2.0)
    groups = fit_networks(shaped, NetworkFitter())
    g = groups["position"]
    assert g.centres.shape == (3, 3, 7) and g.rule_index.shape == (343, 3)
    rng = np.random.default_rng(3)
    s = shaped.loops["north"]
    x = rng.uniform(-1.5, 1.5, (300, 3)) * np.array([s.e_scale, s.e_dot_scale, s.i_scale])
    got = np.array([g(np.stack([xi, xi, xi]))[0] for xi in x])
    want = loop_law_output(s, x)
    assert np.max(np.abs(got - want)) < 0.03 * s.out_max
    assert np.median(np.abs(got - want)) < 0.005 * s.out_max
    linear = loop_law_output(cfg.loops["north"], x)
    assert np.max(np.abs(got - linear)) > 0.1 * s.out_max


def test_that_compiled_and_python_steps_agree_on_7_term_networks():
    cfg = load_config()
    params = load_vehicle()
    groups = fit_networks(cfg, NetworkFitter(n_samples=800))
    from core.estimate import StateEstimate
    from core.rotations import euler_to_quat
    from core.setpoints import PositionTarget

    rng = np.random.default_rng(5)
    for mode in ("offboard-motors", "offboard-attitude"):
        a = FnnHierarchy(NetworkBank(groups), cfg, params, mode)
        b = FnnHierarchy(NetworkBank(groups), cfg, params, mode)
        assert a.fast_path
        b.fast_path = False
        for k in range(200):
            est = StateEstimate(
                t_s=0.02 * k, position_ned_m=rng.normal(0, 1, 3),
                velocity_ned_mps=rng.normal(0, 2, 3),
                quaternion=euler_to_quat(rng.uniform(-0.3, 0.3, 3)),
                rates_frd_rad_s=rng.normal(0, 0.5, 3), motor_speed_rad_s=None)
            tgt = PositionTarget(position_ned_m=rng.normal(0, 1, 3),
                                 velocity_ned_mps=rng.normal(0, 2, 3),
                                 acceleration_ned_mps2=rng.normal(0, 0.5, 3), yaw_rad=0.1)
            ca, cb = a.update(0.02 * k, est, tgt), b.update(0.02 * k, est, tgt)
            if hasattr(ca, "quaternion"):
                np.testing.assert_allclose(ca.quaternion, cb.quaternion, atol=1e-12)
                assert ca.thrust_norm == pytest.approx(cb.thrust_norm, abs=1e-12)
            else:
                np.testing.assert_allclose(ca, cb, atol=1e-12)


def test_that_centred_ranks_are_centred_and_ordered():
    r = centred_ranks(np.array([3.0, 1.0, 2.0]))
    assert list(r) == [0.5, -0.5, 0.0]


def test_that_quick_training_lowers_the_cost_on_held_out_scenarios():
    """``gcs train --quick``'s budget, seed 0: the tuned design's mean cost over held-out
    scenarios (another seed of the distribution) is below its feasible start's."""
    from gcs.studies.tune import QUICK, tune

    r = tune("pid-tuned", QUICK)
    held = r["held_out_cost"]
    assert r["feasible"] and r["margin_deg"] >= MIN_PHASE_MARGIN_DEG
    assert math.isfinite(held["tuned"]) and held["tuned"] < held["feasible_start"]
    assert r["rollouts"] <= QUICK.rollouts() + 2 * QUICK.held_out + QUICK.held_out


def test_that_roll_outs_in_worker_processes_cost_what_they_cost_in_this_one():
    """The tuner's pool (``gcs train --workers``) against the in-process path: two designs of
    each controller on two scenarios, the same costs to the last bit, in the same order."""
    from fnn.scenarios import load_scenario_spec
    from gcs.studies.tune import _Rollouts

    spec = load_scenario_spec()
    scen = draw_scenarios(spec, np.random.default_rng(spec.seed))[:2]
    for kind, dim in (("pid-tuned", 10), ("fnn", 14)):
        us = [np.zeros(dim), np.full(dim, 0.1)]
        jobs = [(u, s) for u in us for s in scen]
        with _Rollouts(kind, scen, workers=1) as serial:
            want = serial.costs(jobs)
        with _Rollouts(kind, scen, workers=2) as pool:
            got = pool.costs(jobs)
        assert got == want and len(set(want)) == len(want), kind


def test_that_the_pid_bandwidth_factor_scales_gains_and_keeps_the_integral_clip():
    from fnn.pid import load_pid_config

    par = PidParametrisation(load_pid_config())
    lam = 0.7
    base, got = par.values(np.zeros(par.dim)), par.values(par.bandwidth_scaled(lam))
    for name, v in base.items():
        field = name.rsplit(".", 1)[1]
        want = v if field.startswith("max_") else v * lam ** (2 if field.startswith("ki") else 1)
        assert got[name] == pytest.approx(want, rel=1e-12), name


@pytest.mark.parametrize("kind", ["pid-tuned", "fnn"])
def test_that_a_repaired_candidate_meets_the_constraint_with_its_ratios_kept(kind):
    """``repair``: an infeasible perturbation of the start becomes the same design with every
    loop's bandwidth scaled by one factor, meeting the constraint on the search's figure (the
    surfaces' own gains); the tuner then judges the built design (for the networks their
    fitted Jacobians, which can differ by ~2 deg: such a candidate is refused, not flown)."""
    from gcs.studies.tune import FnnCandidates, PidCandidates, repair

    c = (PidCandidates if kind == "pid-tuned" else FnnCandidates)(load_vehicle())
    rng = np.random.default_rng(3)
    repaired, built_ok = 0, 0
    for _ in range(12):
        u = rng.standard_normal(c.par.dim) * 0.4
        if c.margin(u) >= MIN_PHASE_MARGIN_DEG:
            continue
        r, lam = repair(c, u)
        if lam == 0.0:  # no factor helps this one: refused, not flown
            continue
        assert 0.2 <= lam < 1.0
        np.testing.assert_allclose(r - u, c.par.bandwidth_scaled(lam), atol=1e-12)
        assert c.margin(r) >= MIN_PHASE_MARGIN_DEG
        repaired += 1
        built_ok += c.build(r)[1] >= MIN_PHASE_MARGIN_DEG
        if built_ok == 2:
            break
    assert repaired >= 2 and built_ok >= 1


def test_that_the_surfaces_file_round_trips(tmp_path):
    from fnn.flight import SURFACE_FIELDS, SURFACE_KEY, load_weights, surfaces_from_file
    from fnn.train import save_weights

    cfg = load_config()
    groups = fit_networks(cfg, NetworkFitter(n_samples=400))
    surf = np.array([[getattr(cfg.loops[n], f) for f in SURFACE_FIELDS] for n in LOOPS])
    surf[0, 4] = 0.7
    p = save_weights(groups, tmp_path / "w.npz", {SURFACE_KEY: surf})
    load_weights(p)
    got = surfaces_from_file(p, cfg)
    assert got.loops["north"].kp_shape == 0.7 and got.loops["east"] == cfg.loops["east"]
    assert set(GROUPS) <= set(groups)


def test_that_an_infeasible_start_is_restored_by_one_bandwidth_factor():
    """The teacher breaks the constraint; the restored start is the teacher with every loop's
    bandwidth scaled by one factor (damping and ratios kept) and meets constraint + 3 deg."""
    from gcs.studies.tune import FnnCandidates, restore_feasibility

    c = FnnCandidates(load_vehicle())
    assert c.margin(np.zeros(c.par.dim)) < MIN_PHASE_MARGIN_DEG
    u = restore_feasibility(c, bandwidth_margin_deg=MIN_PHASE_MARGIN_DEG + 3.0)
    assert c.margin(u) >= MIN_PHASE_MARGIN_DEG + 3.0
    v, base = c.par.values(u), c.base.loops
    lam = v["roll/pitch.kd"] / base["roll"].kd
    assert 0.3 < lam < 1.0
    assert v["roll/pitch.kp"] == pytest.approx(base["roll"].kp * lam**2)
    assert v["north/east.ki"] == pytest.approx(base["north"].ki * lam**3)
    assert v["down.kp"] == pytest.approx(base["down"].kp * lam)
    assert v["north/east.kp_shape"] == 0.0 and v["north/east.out_max"] == base["north"].out_max


def test_that_the_feasibility_searchs_coarse_grid_gives_the_constraints_margin():
    """``restore_feasibility`` computes its margins on every 8th frequency of the constraint's
    grid (``SEARCH_W``): within 1e-3 deg of the full grid's, start and perturbed designs."""
    from fnn.pid import _W
    from gcs.studies.tune import SEARCH_W, FnnCandidates

    c = FnnCandidates(load_vehicle())
    assert len(SEARCH_W) * 8 == len(_W)
    rng = np.random.default_rng(3)
    for u in [np.zeros(c.par.dim), *rng.standard_normal((6, c.par.dim)) * 0.5]:
        assert c.margin(u) == pytest.approx(c.margin(u, _W), abs=1e-3)
