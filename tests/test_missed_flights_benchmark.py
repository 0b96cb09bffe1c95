"""benchmarks/missed_flights.py: why a stair flight is not labelled with its direction."""

import pytest
from conftest import benchmark_module

rf = benchmark_module("real_frames")  # what the script imports by name, as run from benchmarks/
mf = benchmark_module("missed_flights")


def _piece(pixels, label=None, reason=None, raw="stairs", prob=0.9):
    return mf.Piece(segment=0, pixels=pixels, label=label, reason=reason, raw_label=raw, prob=prob,
                    p_stairs=prob if raw == "stairs" else 0.1, treads="0 tread(s)", hidden_foot=0.0)


@pytest.mark.parametrize("pieces, cause", [
    ([], "not found"),
    ([_piece(900, "stairs_up")], None),  # labelled right
    ([_piece(900, "put_on"), _piece(100, "stairs_up")], "wrong"),  # the largest decides the score
    ([_piece(900, "stairs_down")], "wrong"),  # the other direction
    ([_piece(900, None, "below_threshold", "sit", 0.5), _piece(100, "stairs_up")], "drawn on a smaller piece"),
    ([_piece(900, None, "below_threshold", "sit", 0.5), _piece(100, None, "stairs_without_treads", "stairs", 0.97)],
     "sure, not drawn"),
    ([_piece(900, None, "below_threshold", "stairs", 0.6)], "unsure"),
])
def test_the_cause_of_a_missed_flight(pieces, cause):
    assert mf.cause_of("stairs_up", pieces, threshold=0.85) == cause


def _room(i, seed0):
    from semsynth.pipeline import Pipeline

    name, _, cam, frame, spec = rf.rendered_room(i, seed0)
    rows, listed = mf.missed_in_room(name, cam, frame, spec, Pipeline(camera=cam))
    assert listed == 1  # one flight in each of these rooms
    return rows


def test_a_flight_drawn_on_its_first_steps_beside_a_larger_side_piece_is_listed_with_its_pieces():
    """Rendered room 1460038 (RealSense): the flight's first steps are drawn stairs_up; its
    larger side piece, stairs at p = 0.955 with no tread seen and its foot in view, is left
    unlabelled beside them (pipeline._no_furniture_by_flights), so the scoring, which takes
    the largest piece, misses the flight."""
    (row,) = _room(38, 1_460_000)
    assert row.cause == "drawn on a smaller piece" and len(row.pieces) >= 2
    top = row.pieces[0]
    assert top.label is None and top.reason == "stairs_without_treads"
    assert top.raw_label == "stairs" and top.prob >= 0.95 and top.hidden_foot < 0.6
    assert any(p.label == "stairs_up" and p.treads == "flight" for p in row.pieces[1:])


def test_a_flight_behind_a_chair_is_missed_only_without_the_hidden_foot_rule(monkeypatch):
    """Rendered room 1420044 (Kinect v1): drawn stairs_up by its hidden foot; without the
    rule the diagnosis is a sure stairs answer not drawn, its foot hidden over most columns."""
    import semsynth.pipeline as pipeline_mod

    assert _room(44, 1_420_000) == []
    monkeypatch.setattr(pipeline_mod, "HIDDEN_FOOT_SHARE", 1.01)
    (row,) = _room(44, 1_420_000)
    assert row.cause == "sure, not drawn"
    assert max(p.hidden_foot for p in row.pieces if p.raw_label == "stairs") >= 0.8
