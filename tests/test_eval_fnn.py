"""``gcs eval``'s verdicts on hand-made results: each target reads the metric it names."""

from __future__ import annotations

from gcs.studies.eval_fnn import CHAPTER_8, verdicts


def _flight(**kw):
    base = {"completed": True, "crashed": False, "cross_track_rms_m": 0.002,
            "cross_track_max_m": 0.005, "along_track_rms_m": 0.03, "altitude_max_dev_m": 0.02,
            "speed_rms_error_mps": 0.03, "arrival_error_m": 0.02, "arrival_time_s": 20.0}
    return {**base, **kw}


def _results(headwind_fnn_along: float, headwind_static_along: float) -> dict:
    ms = {m: {c: _flight() for c in ("fnn", "fnn-static", "pid")} for m in CHAPTER_8}
    for m in CHAPTER_8:
        ms[m]["pid"] = _flight(cross_track_rms_m=0.01, cross_track_max_m=0.02)
    ms["thesis-gusty-headwind"]["fnn"] = _flight(along_track_rms_m=headwind_fnn_along)
    ms["thesis-gusty-headwind"]["fnn-static"] = _flight(along_track_rms_m=headwind_static_along)
    return {"missions": ms, "extra": {}}


def _verdict(results: dict, start: str) -> bool:
    return next(ok for what, ok, _ in verdicts(results) if what.startswith(start))


def test_that_the_gusty_headwind_is_judged_along_track_not_cross_track():
    # equal cross-track (the noise floor), along-track decides
    assert _verdict(_results(0.02, 0.03), "thesis-gusty-headwind: fnn (adapting) beats")
    assert not _verdict(_results(0.03, 0.02), "thesis-gusty-headwind: fnn (adapting) beats")


def test_that_a_missing_metric_is_not_a_win():
    r = _results(0.02, 0.03)
    r["missions"]["thesis-gusty-headwind"]["fnn"]["along_track_rms_m"] = None
    assert not _verdict(r, "thesis-gusty-headwind: fnn (adapting) beats")


def test_that_the_chapter_8_limits_name_what_is_over():
    r = _results(0.02, 0.03)
    r["missions"]["thesis-no-wind"]["fnn"]["cross_track_max_m"] = 0.2
    name = "thesis-no-wind: chapter 8 accuracy targets"
    what = [(ok, d) for w, ok, d in verdicts(r) if w == name]
    assert what == [(False, "cross_track_max_m=0.2000")]
