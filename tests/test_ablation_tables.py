"""gcs eval's tables from a synthetic run (no flights): the per-seed windy means, their CI over
seeds and the ratio to pid-tuned."""

from __future__ import annotations

import pytest

from gcs.studies.ablation import mean_ci, results_markdown, seed_means


def _res():
    ct = {"pid-tuned": {"a": [0.010, 0.012, 0.011], "b": [0.030, 0.028, 0.032]},
          "fnn": {"a": [0.005, 0.006, 0.004], "b": [0.015, 0.016, 0.014]}}
    flights = {"offboard-motors": {m: {c: {s: {"completed": True, "crashed": False,
                                                 "cross_track_rms_m": v[m][s],
                                                 "along_track_rms_m": 0.01,
                                                 "altitude_rms_m": 0.01}
                                             for s in range(3)} for c, v in ct.items()}
                                   for m in ("a", "b")}}
    return {"seeds": 3, "controllers": ["pid-tuned", "fnn"], "modes": ["offboard-motors"],
            "missions": ["a", "b"], "windy": ["a", "b"], "flights": flights,
            "robustness": {}, "latency": {}, "margins": {}}


def test_that_seed_means_average_the_missions_per_seed():
    sm = seed_means(_res(), "offboard-motors", ["a", "b"], "fnn", "cross_track_rms_m")
    assert sm == pytest.approx({0: 0.010, 1: 0.011, 2: 0.009})


def test_that_the_seed_level_table_gives_the_ratio_to_pid_tuned_per_seed():
    md = results_markdown(_res(), "gcs eval --seeds 3")
    row = next(line for line in md.splitlines() if line.startswith("| fnn | 10.00 | 11.00 |"))
    ratios = [0.010 / 0.020, 0.011 / 0.020, 0.009 / 0.0215]
    m, h = mean_ci(ratios)
    assert row.endswith(f"| {m:.3f} ± {h:.3f} |")


def test_that_a_merged_run_keeps_integer_seeds_for_every_controller():
    import copy

    from gcs.studies.ablation import merge_results

    old = _res()
    new = copy.deepcopy(old)
    new["controllers"] = ["fnn"]
    for per_c in new["flights"]["offboard-motors"].values():
        del per_c["pid-tuned"]
    merged = merge_results(old, new)
    for per_c in merged["flights"]["offboard-motors"].values():
        assert all(set(v) == {0, 1, 2} for v in per_c.values())
    md = results_markdown(merged, "gcs eval --seeds 3")
    assert "| pid-tuned | 20.00 | 20.00 | 21.50 |" in md


def test_that_relabelled_rows_carry_their_flights_and_swap_names():
    from gcs.studies.ablation import relabel_rows

    res = _res()
    res["robustness"] = {"case": {"fnn": {"completed": True}, "pid-tuned": {"completed": False}}}
    out = relabel_rows(res, {"fnn": "fnn-imitation", "pid-tuned": "fnn"})
    mode = out["flights"]["offboard-motors"]
    assert mode["a"]["fnn-imitation"] == res["flights"]["offboard-motors"]["a"]["fnn"]
    assert mode["a"]["fnn"] == res["flights"]["offboard-motors"]["a"]["pid-tuned"]
    assert "pid-tuned" not in mode["a"] and set(mode["a"]["fnn"]) == {0, 1, 2}
    assert out["robustness"]["case"] == {"fnn-imitation": {"completed": True},
                                         "fnn": {"completed": False}}
    assert out["controllers"] == ["fnn", "fnn-imitation"]
    with pytest.raises(ValueError, match="not a row"):
        relabel_rows(res, {"fnn": "fnn-cl"})
