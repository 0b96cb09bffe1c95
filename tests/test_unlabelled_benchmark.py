"""benchmarks/unlabelled.py describes the largest segment of each found furniture object."""

from conftest import benchmark_module

benchmark_module("real_frames")  # what the script imports by name, as run from benchmarks/
unlabelled = benchmark_module("unlabelled")


def test_each_found_object_is_described_and_grouped_by_outcome():
    rows = unlabelled.describe_rooms(4, 940_000)
    assert rows  # four design rooms hold furniture
    for r in rows:
        assert 0.0 < r.purity <= 1.0 and 0.0 < r.cover <= 1.0  # the segment is on the object
        assert r.pixels >= 1 and 0.5 < r.range_m < 6.0
        assert r.outcome in ("right", "wrong", "unlabelled") and r.cls not in ("other", "stairs_up", "stairs_down")
    summary = unlabelled.summarise(rows)
    assert sum(s["objects"] for s in summary) == len(rows)
    for s in summary:
        assert s["purity_least"] <= s["purity"] and s["pixels_least"] <= s["pixels"]
    text = unlabelled.table(summary, markdown=True)
    assert text.count("\n") == len(summary) + 2
