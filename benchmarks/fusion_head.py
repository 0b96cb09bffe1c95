"""Fit, calibrate and report the fusion head (semsynth.learning.fusion) on rendered-room segments.

    OMP_NUM_THREADS=1 python benchmarks/fusion_head.py [--train 1500] [--val 800] [--scenes-train 1000] [--scenes-val 500] [--write] [--json OUT]

1. **Collect** (cached under the cache dir, ``fusion/``, in blocks of BLOCK rooms): the
   i-th room of the "train" and "val" splits (:func:`semsynth.learning.room_segments.room_frame`:
   every sensor model, held-out room and furniture styles in val) goes through the
   default pipeline with the shipped PointNet; every segment the pipeline sends to the
   network is kept with the network's output probabilities, its first resample in metres,
   its point count, the pipeline's verdict (label_reason) and its majority instance truth
   (:func:`~semsynth.learning.room_segments.majority_truth`; mostly floor or mixed
   segments are left out, as in room_segments).
2. **Fit** on train: multinomial logistic regressions and ensembles of one-hidden-layer
   perceptrons (scikit-learn) over :func:`~semsynth.learning.fusion.head_inputs`; the
   regularisation of each and the choice between them by validation log-loss.
3. **Calibrate** on val: a temperature (:func:`semsynth.learning.calibrate.fit_temperature`),
   then the threshold: the lowest probability at which of the labels drawn on validation
   at most MAX_WRONG are wrong (:func:`~semsynth.learning.calibrate.threshold_for`; a
   segment the pipeline calls a wall is never drawn, so it is not counted).
4. **Report**: validation segments drawn right / wrong at the chosen threshold against the
   shipped network alone (at its 0.85 and at its own 5 %-wrong threshold), reliability
   table and ECE, per-class counts. ``--write`` stores the head as
   semsynth/learning/weights/pointnet_semsynth.fusion.json.

The held-out evaluation rooms (benchmarks/real_frames.py, seeds 910000 and 930000) and the
real frames are never used here: ``python benchmarks/real_frames.py --fusion FILE`` scores them.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

CACHE_FORMAT = "f3"  # bump when collect_block's columns change
BLOCK = 25  # rooms per cache file: an interrupted collection loses at most this many
MAX_WRONG = 0.05  # issue #11: "of the labels drawn on validation, at most 5 % are wrong"
OUT = Path(__file__).resolve().parents[1] / "semsynth" / "learning" / "weights" / "pointnet_semsynth.fusion.json"
NEVER_DRAWN = ("wall",)
# benchmarks/real_frames.py's scenes: seeds far from its evaluation rooms (910000..., 930000...)
# and from benchmarks/calibrate.py's (940000...); furniture styles of semsynth.sim.rooms' splits
TIMED_SEGMENTS = 11  # segments of the real Kinect chair frame (issue #11 item 8: "classification of 11 segments")
SCENE_SEEDS = {"train": 100_000, "val": 200_000}
SCENE_STYLES = {"train": "rooms_train", "val": "rooms_val"}
MISSING_LOGIT = -30.0  # bias of an output no training segment had (never answered)
LR_C = (1.0, 10.0)  # inverse L2 strengths tried (chosen by validation log-loss)
# Perceptrons: 64 hidden units (36 x 64 + 64 x 7 numbers each), L2 strengths tried, epochs
# (Adam, no early stopping). On the 1500 + 1000 training rooms, validated on 800 + 500:
# 32 units gave val NLL 0.576, 64 units 0.551, 128 units 0.590, two layers (64, 32) 0.589;
# early stopping (10 % held out of train) stopped too soon (0.578 at 64 units); one random
# start against another moved validation objects right from 43 % to 48 %: hence an ensemble.
MLP_HIDDEN = 64
MLP_ALPHA = (0.03, 0.1)
MLP_EPOCHS = 300
MLP_MEMBERS = 5  # label_reasons the pipeline decides before any probability is read


class _Recorder:
    """The shipped classifier, keeping what it computed for each cloud the pipeline sends."""

    def __init__(self, clf):
        self.clf = clf
        self.threshold = clf.threshold
        self.has_other = clf.has_other
        self.rows: dict[int, tuple] = {}

    def predict_batch(self, clouds, frame="zup"):
        prob, first, counts = self.clf.network_outputs(clouds, frame)
        for c, p, s, n in zip(clouds, prob, first, counts, strict=True):
            self.rows[id(c)] = (p, s, int(n))
        return self.clf.predict_batch(clouds, frame)


def _key(split: str, seed: int, start: int, stop: int) -> str:
    from semsynth.learning import classify, room_segments

    # the rooms and perception (room_segments' hash), the weights and the pipeline that
    # decides which segments the network sees; the features are computed at fit time
    h = hashlib.sha1()
    for p in (classify.DEFAULT_WEIGHTS, Path(classify.__file__).parents[1] / "pipeline.py"):
        h.update(p.read_bytes())
    return f"{split}-{seed}-{start}-{stop}-{CACHE_FORMAT}-{room_segments.source_hash()}-{h.hexdigest()[:10]}"


def collect_block(source: str, split: str, seed: int, start: int, stop: int, clf) -> dict[str, np.ndarray]:
    """Segments of rooms (``source`` "rooms": room_segments' rooms, "scenes": real_frames'
    scenes) start..stop-1 of a split, as arrays (see the module docstring)."""
    import logging

    from real_frames import rendered_room

    from semsynth.classes import FINE_CLASSES, OUTPUT_SEMANTIC, SEMANTIC_OF, FineClass
    from semsynth.io.outputs import segment_image
    from semsynth.learning.room_segments import (
        FLOOR,
        MIN_SHARE,
        OTHER_INDEX,
        class_of,
        majority_truth,
        room_frame,
    )
    from semsynth.pipeline import Pipeline

    logging.getLogger("semsynth.pipeline").setLevel(logging.ERROR)
    sem_index = [OUTPUT_SEMANTIC.index(SEMANTIC_OF[FineClass(c)]) for c in FINE_CLASSES] + [len(OUTPUT_SEMANTIC) - 1]
    cols: dict[str, list] = {k: [] for k in ("probs", "sub", "counts", "fine", "truth", "reason", "share", "room",
                                             "sensor", "room_style", "net_label", "net_prob", "instance", "pixels", "drawn")}
    pipes: dict[str, Pipeline] = {}
    rec = _Recorder(clf)
    for i in range(start, stop):
        if source == "rooms":
            spec, frame, sensor = room_frame(split, i, seed)
            cam, style = frame.camera, spec.kind.split(":", 1)[1]
        else:  # benchmarks/real_frames.py's generator, in the rooms' furniture-style splits and other seeds
            _, sensor, cam, frame, spec = rendered_room(i, SCENE_SEEDS[split] + seed, SCENE_STYLES[split])
            style = "scene:" + spec.kind
        if sensor not in pipes:
            pipes[sensor] = Pipeline(camera=cam, classifier=rec)
        rec.rows.clear()
        res = pipes[sensor].run(frame.depth, name=f"{split}-{i}")
        if res.segmentation is None:
            continue
        seg_ids = segment_image(res).astype(np.int64) - 1
        owner, share = majority_truth(seg_ids, frame.instance, res.segmentation.n_segments)
        pixels = np.bincount(seg_ids[seg_ids >= 0], minlength=res.segmentation.n_segments)
        for s, lab in zip(res.segments, res.labels, strict=True):
            row = rec.rows.get(id(s.points))
            k = int(owner[s.id])
            if row is None or k == FLOOR or share[s.id] < MIN_SHARE:
                continue
            fine = class_of(spec.objects[k].kind)
            p, sub, n = row
            cols["probs"].append(p)
            cols["sub"].append(sub)
            cols["counts"].append(n)
            cols["fine"].append(fine)
            cols["truth"].append(sem_index[fine] if fine != OTHER_INDEX else len(OUTPUT_SEMANTIC) - 1)
            cols["reason"].append(lab.reason or "")
            cols["share"].append(float(share[s.id]))
            cols["room"].append(i)
            cols["sensor"].append(sensor)
            cols["room_style"].append(style)
            cols["net_label"].append(str(lab.prediction.label) if lab.prediction else "")
            cols["net_prob"].append(float(lab.prediction.prob) if lab.prediction else 0.0)
            cols["instance"].append(k)
            # what the pipeline drew (stairs up and down are stairs here), "" nothing
            cols["drawn"].append("" if lab.label is None else str(lab.label).replace("stairs_up", "stairs")
                                 .replace("stairs_down", "stairs"))
            cols["pixels"].append(int(pixels[s.id]))
    n_cls = len(clf.classes)
    out = {k: np.array(v) for k, v in cols.items()}
    if not cols["probs"]:
        out["probs"] = np.zeros((0, n_cls), np.float32)
        out["sub"] = np.zeros((0, clf.points, 3), np.float32)
    out["probs"] = out["probs"].astype(np.float32)
    out["sub"] = out["sub"].astype(np.float32)
    return out


def collect(source: str, split: str, n_rooms: int, seed: int, clf, cache: str | None = None) -> dict[str, np.ndarray]:
    """All segments of the first n_rooms rooms of a split (cached in BLOCK-room files)."""
    from tqdm import tqdm

    from semsynth.io import fileio
    from semsynth.learning.dataset import cache_dir

    folder = cache_dir(cache) / "fusion"
    parts = []
    for start in tqdm(range(0, n_rooms, BLOCK), desc=f"{source} {split} (x{BLOCK})"):
        stop = min(start + BLOCK, n_rooms)
        path = folder / f"{source}-{_key(split, seed, start, stop)}.npz"
        if path.exists():
            z = np.load(path, allow_pickle=False)
            parts.append({k: z[k] for k in z.files})
            continue
        block = collect_block(source, split, seed, start, stop, clf)
        buf = io.BytesIO()
        np.savez(buf, **block)
        fileio.write_bytes(path, buf.getvalue())
        parts.append(block)
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def join(a: dict | None, b: dict | None) -> dict:
    """Two collected sets as one (room indices of ``b`` shifted past ``a``'s); either may be
    None (none of that source asked for: ``--train 0`` collects the scenes alone)."""
    if a is None or b is None:
        return a if b is None else b
    if not len(b["truth"]):
        return a
    b = dict(b)
    b["room"] = b["room"] + int(a["room"].max()) + 1 if len(a["room"]) else b["room"]
    return {k: np.concatenate([a[k], b[k]]) for k in a}


def largest_segments(d: dict) -> np.ndarray:
    """Index of each object's largest segment (by pixels) in a collected set: how
    benchmarks/real_frames.py (issue #11 item 7) scores an object, by its largest segment."""
    key = d["room"].astype(np.int64) * 100_000 + d["instance"].astype(np.int64)
    order = np.lexsort((-d["pixels"], key))
    first = np.ones(len(order), bool)
    first[1:] = key[order][1:] != key[order][:-1]
    return np.sort(order[first])


def _rates(pred: np.ndarray, conf: np.ndarray, truth: np.ndarray, drawable: np.ndarray, t: float | None,
           other: int) -> dict:
    """What threshold t draws (a drawable answer that is no ``other``, at conf >= t): right /
    wrong of the furniture, labels on other things, and the wrong share of all labels drawn
    (what the promise bounds)."""
    drawn = drawable & (pred != other) & (conf >= (1.01 if t is None else t))
    furn = truth != other
    ok = drawn & (pred == truth)
    bad = drawn & (pred != truth)
    return {"threshold": None if t is None else round(float(t), 4), "furniture": int(furn.sum()),
            "other": int((~furn).sum()),
            "right_pct": 100.0 * ok[furn].mean() if furn.any() else None,
            "wrong_pct": 100.0 * bad[furn].mean() if furn.any() else None,
            "label_on_other_pct": 100.0 * drawn[~furn].mean() if (~furn).any() else None,
            "wrong_of_drawn_pct": 100.0 * bad.sum() / max(1, drawn.sum()), "drawn": int(drawn.sum())}


def _standardise(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = x.mean(0)
    scale = x.std(0)
    return mean, np.where(scale > 1e-6, scale, 1.0)


def _as_layers(model, n_out: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """A fitted scikit-learn LogisticRegression or MLPClassifier as dense layers over all
    n_out outputs (a class never seen in training gets a bias of MISSING_LOGIT)."""
    if hasattr(model, "coefs_"):
        ws, bs = [w.copy() for w in model.coefs_], [b.copy() for b in model.intercepts_]
    else:
        ws, bs = [model.coef_.T.copy()], [model.intercept_.copy()]
    w_full = np.zeros((ws[-1].shape[0], n_out))
    b_full = np.full(n_out, MISSING_LOGIT)
    w_full[:, model.classes_] = ws[-1]
    b_full[model.classes_] = bs[-1]
    return [*zip(ws[:-1], bs[:-1], strict=True), (w_full, b_full)]


def _candidates():
    """(name, [estimators]) to try: logistic regressions (one member) and ensembles of
    MLP_MEMBERS perceptrons from different random starts."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.neural_network import MLPClassifier

    for c in LR_C:
        yield f"logistic C={c}", [LogisticRegression(C=c, max_iter=3000)]
    for a in MLP_ALPHA:
        yield (f"{MLP_MEMBERS} x mlp {MLP_HIDDEN} alpha={a}",
               [MLPClassifier(hidden_layer_sizes=(MLP_HIDDEN,), alpha=a, max_iter=MLP_EPOCHS, random_state=k)
                for k in range(MLP_MEMBERS)])


def fit_and_report(train: dict, val: dict, test: dict | None, write: bool) -> dict:
    """Fit the candidates on train, choose one by validation log-loss, calibrate and choose
    the threshold on validation (objects scored by their largest segment, as
    benchmarks/real_frames.py scores them), report validation and test-split numbers against
    the network alone."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    from semsynth.classes import OUTPUT_SEMANTIC
    from semsynth.learning.calibrate import (
        expected_calibration_error,
        fit_temperature,
        reliability,
        threshold_for,
    )
    from semsynth.learning.classify import load_default
    from semsynth.learning.fusion import FusionHead, head_inputs

    other = len(OUTPUT_SEMANTIC) - 1
    names = [str(c) for c in OUTPUT_SEMANTIC]
    clf = load_default(fusion=None)
    to_sem = clf._to_semantic  # network outputs -> its semantic classes (no other)

    def inputs(d):
        return head_inputs(d["probs"], d["sub"], d["counts"]), d["truth"].astype(int)

    xtr, ytr = inputs(train)
    xva, yva = inputs(val)
    mean, scale = _standardise(xtr)
    ztr = (xtr - mean) / scale
    best, tried = None, {}
    for name, models in _candidates():
        t0 = time.perf_counter()
        with warnings.catch_warnings():  # Adam's "not converged" after MLP_EPOCHS: the epochs are chosen
            warnings.simplefilter("ignore", ConvergenceWarning)
            members = [_as_layers(m.fit(ztr, ytr), len(OUTPUT_SEMANTIC)) for m in models]
        head = FusionHead(tuple(clf.classes), mean, scale, members)
        p = np.clip(head.proba_from_inputs(xva), 1e-12, 1)
        nll = float(-np.log(p[np.arange(len(yva)), yva]).mean())
        tried[name] = {"val_nll": round(nll, 4), "val_accuracy": round(float((p.argmax(1) == yva).mean()), 4),
                       "fit_s": round(time.perf_counter() - t0, 1)}
        print(f"  {name}: val NLL {nll:.4f}, accuracy {tried[name]['val_accuracy']:.3f}")
        if best is None or nll < best[0]:
            best = (nll, name, head)
    _, name, head = best
    head.temperature = fit_temperature(head.logits(xva), yva)

    def evaluate(d, x, y, thr=None):
        """Per level (segments, objects): fusion and network answers, what they draw."""
        p = head.proba_from_inputs(x)
        pred, conf = p.argmax(1), p.max(1)
        sem = d["probs"] @ to_sem
        npred, nconf = sem.argmax(1), sem.max(1)
        pipe_drawn = d["drawn"] != ""  # what the pipeline drew with the network alone (its 0.85, its rules)
        net_name = np.array([names.index(n) if n in names else other for n in d["drawn"]])
        drawable = d["reason"] != NEVER_DRAWN[0]
        out = {}
        for level, idx in (("segments", np.arange(len(y))), ("objects", largest_segments(d))):
            out[level] = dict(pred=pred[idx], conf=conf[idx], y=y[idx], drawable=drawable[idx],
                              npred=npred[idx], nconf=nconf[idx], pipe=pipe_drawn[idx], net=net_name[idx])
        return out, p

    ev, pva = evaluate(val, xva, yva)
    o = ev["objects"]
    thr = threshold_for(o["conf"], o["pred"] == o["y"], o["drawable"] & (o["pred"] != other), MAX_WRONG)
    nthr = threshold_for(o["nconf"], o["npred"] == o["y"], o["drawable"], MAX_WRONG)
    head.threshold = thr

    def table(e):
        rows = {}
        for level, v in e.items():
            rows[level] = {
                "fusion": _rates(v["pred"], v["conf"], v["y"], v["drawable"], thr, other),
                "network_in_pipeline": _rates(v["net"], np.ones(len(v["y"])), v["y"], v["pipe"], 0.0, other),
                "network_own_5pct": _rates(v["npred"], v["nconf"], v["y"], v["drawable"], nthr, other),
            }
        return rows

    report = {
        "segments": {"train": len(ytr), "val": len(yva),
                     "train_classes": {names[c]: int((ytr == c).sum()) for c in range(other + 1)},
                     "train_rooms": args_rooms(train), "val_rooms": args_rooms(val)},
        "candidates": tried, "chosen": name, "temperature": head.temperature, "threshold": thr,
        "network_threshold_5pct": nthr, "val": table(ev),
    }
    sets = [("val", val, xva, yva, pva)]
    if test is not None and len(test["truth"]):
        xte, yte = inputs(test)
        et, pte = evaluate(test, xte, yte)
        report["test_split"] = table(et)
        sets.append(("test_split", test, xte, yte, pte))
    for key, d, _x, y, p in sets:
        sem = d["probs"] @ to_sem
        report[key + "_calibration"] = {
            "ece_fusion": expected_calibration_error(p.max(1), p.argmax(1) == y),
            "ece_network": expected_calibration_error(sem.max(1), sem.argmax(1) == y),
            "reliability_fusion": reliability(p.max(1), p.argmax(1) == y),
            "confusion_fusion": np.bincount(y * (other + 1) + p.argmax(1), minlength=(other + 1) ** 2)
            .reshape(other + 1, other + 1).tolist(),
        }
    head.meta = {"fitted_on": f"{len(ytr)} segments of {args_rooms(train)} train-split rendered rooms "
                              "(semsynth.learning.room_segments.room_frame, seed 0)",
                 "calibrated_on": f"{len(yva)} segments ({len(o['y'])} objects) of {args_rooms(val)} val-split rooms",
                 "model": name, "max_wrong": MAX_WRONG,
                 "promise": f"of the labels drawn on validation objects (each by its largest segment) at "
                            f"p >= threshold, at most {MAX_WRONG:.0%} are wrong",
                 "made_by": "benchmarks/fusion_head.py"}
    report["inference"] = time_head(head, val)
    print(summary_text(report))
    if write:
        head.save(OUT)
        print(f"wrote {OUT}")
    return report


def time_head(head, d: dict, per_frame: int = TIMED_SEGMENTS, reps: int = 200) -> dict:
    """Milliseconds the head adds to one frame of ``per_frame`` segments (geometry features
    from the resamples and the dense layers; one thread), median and worst of ``reps`` runs
    over consecutive validation segments."""
    n = len(d["truth"])
    times = []
    for r in range(reps):
        i = (r * per_frame) % max(1, n - per_frame)
        sl = slice(i, i + per_frame)
        t0 = time.perf_counter()
        head.predict_proba(d["probs"][sl], d["sub"][sl], d["counts"][sl])
        times.append(1000 * (time.perf_counter() - t0))
    return {"segments_per_frame": per_frame, "median_ms": float(np.median(times)), "worst_ms": float(np.max(times)),
            "p90_ms": float(np.percentile(times, 90))}


def summary_text(report: dict) -> str:
    """The report's tables as Markdown (what docs/MODEL_CARD.md quotes)."""
    lines = [f"chosen: {report['chosen']}, temperature {report['temperature']:.3f}, threshold "
             f"{report['threshold']}, network alone at 5 % wrong: {report['network_threshold_5pct']}", ""]
    head = "| set | level | model | threshold | furniture | right % | wrong % | other | label on other % | wrong of drawn % |"
    lines += [head, "|" + "---|" * 10]
    for key in ("val", "test_split"):
        for level, rows in report.get(key, {}).items():
            for m, r in rows.items():
                f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
                lines.append(f"| {key} | {level} | {m} | {r['threshold']} | {r['furniture']} | {f(r['right_pct'])} | "
                             f"{f(r['wrong_pct'])} | {r['other']} | {f(r['label_on_other_pct'])} | "
                             f"{f(r['wrong_of_drawn_pct'])} |")
    inf = report.get("inference")
    if inf:
        lines += ["", f"head inference, {inf['segments_per_frame']} segments a frame: median {inf['median_ms']:.3f} ms, "
                      f"p90 {inf['p90_ms']:.3f} ms, worst {inf['worst_ms']:.3f} ms (one thread)"]
    for key in ("val", "test_split"):
        cal = report.get(key + "_calibration")
        if cal:
            lines += ["", f"{key}: ECE fusion {cal['ece_fusion']:.3f}, network alone {cal['ece_network']:.3f}", "",
                      reliability_table(cal["reliability_fusion"])]
    return "\n".join(lines)


def args_rooms(d: dict) -> int:
    return int(len(np.unique(d["room"])))


def reliability_table(rows: list[dict]) -> str:
    """Markdown reliability table (confidence bin, segments, mean confidence, accuracy)."""
    lines = ["| confidence | segments | mean confidence | accuracy |", "|---|---|---|---|"]
    for r in rows:
        if r["n"]:
            lines.append(f"| {r['lo']:.1f}-{r['hi']:.1f} | {r['n']} | {r['confidence']:.2f} | {r['accuracy']:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", type=int, default=1500, help="train-split rooms")
    ap.add_argument("--val", type=int, default=800, help="val-split rooms")
    ap.add_argument("--scenes-train", type=int, default=1000, help="train scenes (real_frames' generator)")
    ap.add_argument("--scenes-val", type=int, default=500, help="val scenes (real_frames' generator)")
    ap.add_argument("--test", type=int, default=150, help="test-split rooms (segment-level report only)")
    ap.add_argument("--seed", type=int, default=0, help="room seed (room_segments.room_frame)")
    ap.add_argument("--cache", help="cache dir (default $SEMSYNTH_CACHE or ~/.cache/semsynth)")
    ap.add_argument("--collect-only", action="store_true", help="collect (and cache) the segments, fit nothing")
    ap.add_argument("--write", action="store_true", help=f"write the fitted head to {OUT.relative_to(OUT.parents[3])}")
    ap.add_argument("--json", type=Path, help="write the report here")
    args = ap.parse_args(argv)
    if not args.collect_only and (not (args.train or args.scenes_train) or not (args.val or args.scenes_val)):
        ap.error("the head needs training and validation segments: --train or --scenes-train, and --val or --scenes-val")
    from semsynth.learning.classify import load_default

    clf = load_default()
    clf.set_fusion(None)
    t = time.perf_counter()
    scenes = {sp: collect("scenes", sp, n, args.seed, clf, args.cache) if n else None
              for sp, n in (("train", args.scenes_train), ("val", args.scenes_val))}
    rooms = {sp: collect("rooms", sp, n, args.seed, clf, args.cache) if n else None
             for sp, n in (("train", args.train), ("val", args.val))}
    train, val = join(rooms["train"], scenes["train"]), join(rooms["val"], scenes["val"])
    test = collect("rooms", "test", args.test, args.seed, clf, args.cache) if args.test else None
    n_segs = {k: 0 if d is None else len(d["truth"]) for k, d in (("train", train), ("val", val))}
    print(f"segments: train {n_segs['train']}, val {n_segs['val']} ({time.perf_counter() - t:.0f} s)")
    if args.collect_only:
        return 0
    report = fit_and_report(train, val, test, args.write)
    text = json.dumps(report, indent=1, default=float)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
