"""Simulated psychophysics: the procedures give back known thresholds, the anchors load, the
fitted finger is the default, the Loomis observer behaves as its rule says, and --json keeps its schema."""

from __future__ import annotations

import json
import math
from dataclasses import fields, replace

import numpy as np
import pytest

from semsynth.cli import main
from semsynth.tactile import psychophysics as ps
from semsynth.tactile.loomis import luce_confusion
from semsynth.tactile.touch import FingerModel


def test_every_anchor_loads_with_numbers_units_and_a_citation():
    for name in ps.EXPERIMENTS:
        a = ps.human_anchor(name)
        assert a["name"] == name and "unit" in a and "procedure" in a
        c = a["citation"]
        assert c["authors"] and c["title"] and c["journal"]
        assert isinstance(a["used_in_fit"], bool)
    assert not ps.human_anchor("shapes")["used_in_fit"] and not ps.human_anchor("braille")["used_in_fit"]
    assert ps.human_anchor("grating_orientation")["human"] == 0.94


def test_yes_no_procedure_returns_a_known_threshold():
    # A dot wider than the patch lights every receptor equally, wherever the lattice lands, so
    # the ideal observer's d' is exactly h sqrt(M) / noise: threshold 1.35 noise / sqrt(M).
    f = replace(FingerModel(), noise_mm=0.05, skin_sd_mm=0.0)
    m = len(ps.receptors(f))
    known_um = 1e3 * ps.DPRIME_THRESHOLD * f.noise_mm / math.sqrt(m)
    hs = np.geomspace(known_um / 4, known_um * 4, 13)
    r = ps.dot_height(f, width_mm=40.0, heights_um=hs, n_trials=600, seed=1)
    assert r["threshold_um"] == pytest.approx(known_um, rel=0.15)


def test_weibull_fit_recovers_the_75_percent_point():
    a, b = 0.9, 3.0
    x = [0.35, 0.5, 0.75, 1.0, 1.2, 1.5, 2.0, 3.0]
    pc = [0.5 + 0.5 * (1 - math.exp(-(v / a) ** b)) for v in x]
    known = a * math.log(2) ** (1 / b)
    assert ps.weibull_threshold(x, pc, 10_000) == pytest.approx(known, rel=0.01)
    assert ps.weibull_threshold(x, [0.5] * 8, 100) == math.inf


def test_grating_threshold_grows_with_the_skin_filter():
    f = FingerModel()
    sharp = ps.grating_orientation(f, n_trials=150, seed=2)["threshold_mm"]
    blurred = ps.grating_orientation(replace(f, skin_sd_mm=0.6), n_trials=150, seed=2)["threshold_mm"]
    assert blurred > 1.3 * sharp
    # near chance at the finest width, near perfect at the coarsest (as people: the skin enters
    # wider grooves deeper, groove_depth_mm)
    r = ps.grating_orientation(f, n_trials=150, seed=2)
    assert r["p_correct"][0] < 0.65 and r["p_correct"][-1] > 0.95


def test_gap_signal_grows_with_the_depth_the_skin_enters():
    # With the entry depth proportional to the width the ideal observer's d' grows faster than
    # linearly in the gap (d' ~ depth * sqrt(receptors over the gap) ~ g^1.5): the slope above
    # 0.7 mm is steep, unlike a constant depth (d' ~ sqrt(g), a quarter of people's slope).
    r = ps.gap_detection(FingerModel(), n_trials=300, seed=3)
    d = dict(zip(r["gaps_mm"], r["dprime"], strict=True))
    assert d[2.0] - d[1.0] > 1.5 * (d[1.0] - d[0.6]) > 0
    assert ps.groove_depth_mm(2.0, ps.human_anchor("gap_detection")) == pytest.approx(
        2 * ps.groove_depth_mm(1.0, ps.human_anchor("gap_detection")))


def test_scan_counts_the_pins_a_moving_patch_feels():
    # scan_looks counts, per offset, the path samples whose feel_batch percept contains that pin
    from semsynth.tactile.device import load_device
    from semsynth.tactile.touch import feel_batch

    f = FingerModel()
    spec = load_device("hyperbraille")
    path = ps.scan_path(f, (3, 2), spec.pitch_mm)
    assert len(np.unique(path[:, 1])) == 1  # a braille cell takes one stroke
    r0, c0 = 30, 60
    offsets = np.array([(dr, dc) for dr in range(-4, 5) for dc in range(-6, 7)])
    looks = ps.scan_looks(f, spec.pitch_mm, offsets, path)
    for (dr, dc), n in zip(offsets, looks, strict=True):
        lv = np.zeros((spec.rows, spec.cols), np.int8)
        lv[r0 + dr, c0 + dc] = 1
        xs = (c0 + 0.5) * spec.pitch_mm + path[:, 0]
        ys = (r0 + 0.5) * spec.pitch_mm + path[:, 1]
        assert (feel_batch(f, spec, lv, xs, ys) == 1).any(axis=(1, 2)).sum() == n


def test_scanning_reads_braille_better_than_one_static_reading():
    f = FingerModel()
    pats = ps.braille_patterns()
    static = ps.pattern_identification(pats, "hyperbraille", f, "ideal", 30, 0, "braille", scan=False)
    scanned = ps.pattern_identification(pats, "hyperbraille", f, "ideal", 30, 0, "braille")
    assert np.trace(scanned) > 1.5 * np.trace(static)
    # no readings at all: chance; looks=None is one reading per pin
    from semsynth.tactile.legibility import ideal_observer, label_windows

    ls = ps._pattern_set("braille", pats)
    spec = __import__("semsynth.tactile.device", fromlist=["load_device"]).load_device("hyperbraille")
    win = label_windows(ls, spec, f)
    off = np.array([(a, b) for a in range(-2, 3) for b in range(-2, 2)])
    one = ideal_observer(win, off, f, spec.pitch_mm, 20, np.random.default_rng(5))
    ones = ideal_observer(win, off, f, spec.pitch_mm, 20, np.random.default_rng(5), looks=np.ones(len(off)))
    assert (one == ones).all()


def test_level_identification_matches_the_closed_form_and_a_noiseless_finger():
    f = replace(FingerModel(), gain_sd=0.5)
    conf = ps.level_identification(f, list(range(1, 9)), n_trials=2000, seed=0, additive=False)
    acc = np.diag(conf) / conf.sum(1)
    assert int((acc >= 0.5).sum()) == ps.embosser_counts(0.5)[0]
    perfect = replace(FingerModel(), gain_sd=0.0, noise_mm=0.001)
    c = ps.level_identification(perfect, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5], n_trials=200, seed=0)
    assert ps.levels_told_apart(c) == 6
    lo, hi = ps.fit_gain_sd()[1]
    assert ps.embosser_counts(lo)[0] == 2 and ps.embosser_counts(hi)[0] == 2


def test_default_finger_is_the_shipped_fit_and_reproduces_its_anchors():
    from importlib import resources

    import yaml

    shipped = yaml.safe_load(resources.files("semsynth.tactile.human").joinpath("finger_fitted.yaml").read_text())
    default = FingerModel()
    assert {f.name: getattr(default, f.name) for f in fields(FingerModel)} == shipped
    cost, got = ps._fit_cost(default, n_trials=200, seed=0)
    assert got["grating_mm"] == pytest.approx(0.94, rel=0.2)
    assert got["gap_mm"] == pytest.approx(0.87, rel=0.2)
    worse, _ = ps._fit_cost(replace(default, skin_sd_mm=3 * default.skin_sd_mm), n_trials=200, seed=0)
    assert worse > cost


def test_luce_rule_hand_case_and_identical_templates():
    t = np.array([[0.0, 0.0], [0.36, 0.0]])  # compressed distance sqrt(0.36) = 0.6, scale 0.3 -> D = 2
    p = luce_confusion(t, np.array([0, 1]), np.ones(2), t, np.array([0, 1]), 2, scale=0.3)
    assert p[0, 0] == pytest.approx(1 / (1 + math.exp(-2.0)))
    same = luce_confusion(t[:1], np.array([0]), np.ones(1), np.vstack([t[:1], t[:1]]), np.array([0, 1]), 2, 0.3)
    assert same[0, 0] == pytest.approx(0.5)


def test_loomis_observer_in_legibility_orders_sets_like_their_distances():
    from semsynth.tactile.legibility import legibility

    a = legibility("zatout2021", "basisr", n_trials=200, observer="loomis").report
    b = legibility("distinct5", "basisr", n_trials=200, observer="loomis").report
    assert a["observer"] == "loomis" and b["accuracy_explored"] > a["accuracy_explored"]
    assert set(a["it_touch"]) >= {"bits", "ml_bits", "ci95"}


def test_cli_json_schema(tmp_path, capsys):
    rc = main(["psychophysics", "--out", str(tmp_path), "--device", "dotpad", "--trials", "20", "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"experiments", "shapes"}
    names = {e["name"] for e in data["experiments"]}
    assert names == set(ps.EXPERIMENTS)
    for e in data["experiments"]:
        assert set(e) == {"name", "measure", "model", "human", "tolerance", "ok", "source"}
        assert isinstance(e["ok"], bool)
    assert set(data["shapes"]["accuracy"]) == set(ps.SHAPES)
    assert set(data["shapes"]["confusion"]["circle"]) == set(ps.SHAPES)
    assert (tmp_path / "curves.png").stat().st_size > 0 and (tmp_path / "shapes_confusion.png").exists()
    assert main(["psychophysics", "--out", str(tmp_path), "--observer", "loomis", "--device", "dotpad",
                 "--trials", "20", "--json"]) == 0


def test_cli_bad_finger_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "f.yaml"
    bad.write_text("skin_sd_mm: -1\n")
    assert main(["psychophysics", "--finger", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "f.yaml" in err and len(err.strip().splitlines()) == 1


def test_env_observer_option_reaches_the_agents_reading():
    import gymnasium as gym

    from semsynth.envs.agents import make_agent, run_episodes
    from semsynth.errors import InputError

    rates = {}
    for obs in ("template", "loomis"):
        env = gym.make("SemSynth/TactileIdentify-v0", label_set="zatout2021", observer=obs)
        assert env.unwrapped.observer == obs
        agent = make_agent("raster", env, 0)
        assert agent.ident.observer == obs
        rates[obs] = run_episodes(env, agent, 12, seed=0)[1]["success_rate"]
    # the Luce reader sometimes names the runner-up: it cannot beat the best-template reader
    assert rates["loomis"] <= rates["template"]
    with pytest.raises(InputError):
        gym.make("SemSynth/TactileIdentify-v0", observer="psychic")


def test_frame_height_coding_draws_the_class_as_a_ring():
    from semsynth.tactile.labels import load_label_set

    ls = load_label_set("distinct5f")
    assert ls.height_coding == "frame" and ls.designed_against == "ideal, prefit"
    s0, s1, s2 = (ls.stamp("sit", 3 + k) for k in range(3))
    assert s0.shape == (7, 7)
    ring = np.ones((7, 7), bool)
    ring[1:-1, 1:-1] = False
    assert (s0[ring] == -1).all() and (s2[ring] == 3).all() and 0 < (s1[ring] == 3).sum() < ring.sum()
    # every label stands at level 3 whatever its class; the plain set still codes by levels
    assert set(np.unique(s2[1:-1, 1:-1])) <= {-1, 3}
    assert load_label_set("distinct5").stamp("sit", 5).max() == 5


def test_held_out_marks_what_the_design_never_saw():
    from semsynth.tactile.legibility import held_out

    fitted = FingerModel()
    assert held_out("", "ideal", fitted) == "-"
    assert held_out("ideal, prefit", "ideal", fitted) == "finger"
    assert held_out("ideal, prefit", "loomis", fitted) == "observer and finger"
    assert held_out("loomis, fitted", "loomis", fitted) == "none"
    assert held_out("loomis, fitted", "ideal", replace(fitted, noise_mm=0.2)) == "observer and finger"


def test_design_surrogates_rank_identical_labels_worst():
    from semsynth.label_sets import design
    from semsynth.tactile.labels import RAISE, load_label_set

    P = np.stack([lab.pattern == RAISE for lab in load_label_set("distinct5").labels.values()]).astype(float)
    twin = P.copy()
    twin[1] = twin[0]  # two identical labels
    for obs, finger in (("ideal", "designed"), ("loomis", "fitted")):
        setups = design._setups(finger)
        good, bad = design.predicted_errors(P, setups, obs), design.predicted_errors(twin, setups, obs)
        assert (bad >= good - 1e-12).all() and bad.mean() > good.mean() + 0.02


def test_study_simulate_records_the_observer(tmp_path):
    from semsynth.studies.simulate import simulate_participant

    path = simulate_participant("label_sets_pilot", "raster", "p-000", tmp_path, observer="loomis")
    first = json.loads(path.read_text().splitlines()[0])
    assert first["type"] == "session_start" and first["observer"] == "loomis"


def test_fit_moves_a_wrong_finger_onto_the_threshold_anchors(tmp_path):
    wrong = replace(FingerModel(), skin_sd_mm=0.8, noise_mm=0.05)
    before, _ = ps._fit_cost(wrong, n_trials=60, seed=0)
    fit = ps.fit_finger(wrong, n_trials=60, grid_points=3, max_iter=8, n_seeds=1)
    after, got = ps._fit_cost(fit["finger"], n_trials=60, seed=0)
    assert after < 0.5 * before
    assert got["grating_mm"] == pytest.approx(0.94, rel=0.35) and got["gap_mm"] == pytest.approx(0.87, rel=0.35)
    assert fit["anchors"] == ["grating_orientation", "gap_detection", "height_levels"]  # no shapes, no braille
    path = tmp_path / "f.yaml"
    path.write_text(ps.finger_yaml(fit))
    assert FingerModel.from_yaml(path) == fit["finger"]


def test_shapes_are_rasterised_by_area_coverage_at_one_size():
    """Area coverage, not the pin grid, sets the geometry: at 9 pins the cross's arms are 3 pins
    (1/3 of the box), the rhombus is inside the circle, the shapes are mirror-symmetric, and each
    outline is its solid's boundary (same extent, empty inside)."""
    for size in (7, 9, 11, 13):
        sp = ps.shape_patterns(size)
        s, o = sp["solid"], sp["outline"]
        assert s["square"].all() and not (s["rhombus"] & ~s["circle"]).any()
        assert (s["inverted_triangle"] == s["triangle"][::-1]).all()
        for k in ps.SHAPES:
            assert (s[k] == s[k][:, ::-1]).all()
            assert not (o[k] & ~s[k]).any() and o[k].sum() < s[k].sum()
            rows, cols = np.nonzero(s[k])
            orow, ocol = np.nonzero(o[k])
            assert (rows.min(), rows.max(), cols.min(), cols.max()) == (orow.min(), orow.max(), ocol.min(), ocol.max())
    c9 = ps.shape_patterns(9)["solid"]["cross"]
    assert c9[0].sum() == 3 and c9[4].sum() == 9 and c9[3:6].all() and not c9[:3, :3].any()
    assert ps.shape_patterns(9, cross_arm=1 / 9)["solid"]["cross"][0].sum() == 1  # the arm follows the geometry
    # the triangle's apex is at the far side (row 0), its base at the reader
    t = ps.shape_patterns(9)["solid"]["triangle"]
    assert t[0].sum() == 1 and t[-1].all()


def test_area_distances_match_geometry_and_the_row_width_profiles():
    d = ps.shape_area_distances(n=600)
    assert d["circle-rhombus"] == pytest.approx(math.pi - 2, abs=0.01)  # the rhombus lies inside the circle
    assert d["square-circle"] == pytest.approx(4 - math.pi, abs=0.01)
    assert d["square-triangle"] == pytest.approx(2.0, abs=0.01)
    # every row of every shape is one centred interval, so the area between two shapes equals the
    # L1 distance between their row widths: a reader of stroke widths measures the same distances
    n = 600
    g = (np.arange(n) + 0.5) / n * 2 - 1
    reg = ps.shape_regions(g[None, :], g[:, None], 1 / 3)
    width = {k: v.sum(1) * (2 / n) for k, v in reg.items()}
    for i, a in enumerate(ps.SHAPES):
        for b in ps.SHAPES[i + 1:]:
            assert np.abs(width[a] - width[b]).sum() * (2 / n) == pytest.approx(d[f"{a}-{b}"], abs=0.01)


def test_shapes_experiment_runs_every_size_and_pools_them():
    r = ps.shapes_experiment(FingerModel(), ["dotpad"], "loomis", 20, 0, sizes=[7, 9])
    assert r["details"]["shape_pins"] == [7, 9] and set(r["details"]["sizes"]) == {"7", "9"}
    for v in r["details"]["sizes"].values():
        assert {f["measure"] for f in v["findings"]} == {f["measure"] for f in r["findings"]}
    conf = r["details"]["devices"]["dotpad"]["solid"]["confusion"]
    # 20 trials x 7 exploration lengths x 2 sizes per shown shape
    assert np.asarray(conf).sum(1).tolist() == [20 * len(ps.SCAN_TIMES) * 2] * len(ps.SHAPES)
    assert r["details"]["area_distances"]["rhombus-cross"] < r["details"]["area_distances"]["circle-rhombus"]


def test_a_template_observer_confuses_the_shapes_nearest_in_area():
    """The documented reason the circle/rhombus finding fails: a relief-template observer's most
    frequent confusion is the shape nearest in area (rhombus: the cross, 0.67 of the box's 4)."""
    r = ps.shapes_experiment(replace(FingerModel(), noise_mm=0.9), ["dotpad"], "ideal", 200, 1, sizes=[9])
    p = r["confusion"]["rhombus"]
    assert max((v, k) for k, v in p.items() if k != "rhombus")[1] == "cross"


def test_no_area_template_puts_circle_next_to_rhombus():
    """The reason given in docs/FINGER.md, checked on the geometry itself: for every plausible arm
    width, raw or pressure-normalised, the circle's nearest shape is never the rhombus (rhombus
    and square are both nested with the circle, and the square's area ratio, pi / 4, beats the
    rhombus's, 2 / pi); by raw area the rhombus's nearest is always the cross."""
    def near(shape, table, larger_is_nearer):
        pairs = {k: v for k, v in table.items() if shape in k.split("-")}
        best = (max if larger_is_nearer else min)(pairs, key=pairs.get)
        return next(s for s in best.split("-") if s != shape)

    for arm in (1 / 5, 1 / 4, 1 / 3, 0.4):
        d, c = ps.shape_area_distances(arm, n=400), ps.shape_cosines(arm, n=400)
        assert near("circle", d, False) in {"square", "cross"} and near("circle", c, True) == "square"
        assert near("rhombus", d, False) == "cross"
    # with pressure-normalised templates a thin cross leaves the rhombus nearest the circle
    assert near("rhombus", ps.shape_cosines(1 / 5, n=400), True) == "circle"


def test_equal_area_shapes_tie_the_circle_between_square_and_rhombus():
    """Drawn at equal area instead of in one box (docs/FINGER.md, "What stays unexplained"),
    the rhombus is the square turned 45 degrees, so a template observer finds the circle
    exactly as near both, and the square's own nearest is the circle at that distance: no
    sizing makes circle and rhombus each other's nearest while the square stays easy."""
    d = ps.shape_area_distances(n=600, equal_area=True)
    assert d["square-circle"] == pytest.approx(d["circle-rhombus"], abs=0.01)
    near = {s: min((d.get(f"{s}-{t}", d.get(f"{t}-{s}")), t) for t in ps.SHAPES if t != s) for s in ps.SHAPES}
    assert near["rhombus"][1] == "circle"
    assert near["square"][1] == "circle" and near["square"][0] == pytest.approx(near["circle"][0], abs=0.01)
    # and the cross, farther from everything than the square is from the circle, would be easier
    assert near["cross"][0] > near["square"][0] + 0.2
