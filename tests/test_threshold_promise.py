"""benchmarks/threshold_promise.py: replaying higher thresholds on a low-threshold run."""

from __future__ import annotations

import json

import pytest
from conftest import benchmark_module


@pytest.fixture(scope="module")
def tp():
    return benchmark_module("threshold_promise")


def _obj(cls, label, raw, prob, found=True, certain=True):
    return {"cls": cls, "label": label, "raw_label": raw, "prob": prob, "found": found, "certain": certain}


OBJECTS = [
    _obj("sit", "sit", "sit", 0.97),            # right, sure
    _obj("sit", "sit", "sit", 0.62),            # right, unsure: gone above 0.62
    _obj("put_on", "sit", "sit", 0.72),         # wrong furniture label until 0.72
    _obj("other", "put_in", "put_in", 0.58),    # a label on a wall until 0.58
    _obj("stairs_up", "stairs_up", "stairs", 0.31),  # treads decide: kept at every threshold
    _obj("sit", "sit", "stairs", 0.93),         # stairs fallback (label != raw): kept
    _obj("sit", "sit", "sit", 0.99, found=False),  # not found: never drawn
    _obj("put_on", None, "put_on", 0.40),       # unlabelled at the run's threshold
]


def test_replay_drops_labels_under_the_threshold_and_keeps_stairs(tp):
    assert tp.replay(OBJECTS, 0.5) == ["sit", "sit", "sit", "put_in", "stairs_up", "sit", None, None]
    assert tp.replay(OBJECTS, 0.75) == ["sit", None, None, None, "stairs_up", "sit", None, None]


def test_promise_counts_and_the_chosen_threshold(tp, tmp_path, capsys):
    p = tp.promise(OBJECTS, 0.5)
    assert (p["furniture"], p["other"], p["right"], p["wrong_furniture"], p["on_other"]) == (7, 1, 4, 1, 1)
    assert p["drawn"] == 6 and p["wrong_of_drawn_pct"] == pytest.approx(100 * 2 / 6)
    q = tp.promise(OBJECTS, 0.75)
    assert (q["right"], q["wrong_furniture"], q["on_other"], q["wrong_of_drawn_pct"]) == (3, 0, 0, 0.0)
    run = tmp_path / "run.json"
    run.write_text(json.dumps({"rooms": {"objects": OBJECTS}}))
    assert tp.main([str(run)]) == 0
    assert "at most 5 % of the drawn labels wrong: 0.75" in capsys.readouterr().out


def test_bad_run_file_is_one_line_and_exit_2(tp, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert tp.main([str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.json" in err[0]
