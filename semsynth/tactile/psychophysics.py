"""Simulated psychophysics: the classic touch experiments run on the finger model, beside people.

Why: every legibility number in the project rests on the finger's parameters. This module
runs the published procedures on the model (and an observer) and sets each result beside the
human figure in ``semsynth/tactile/human/*.yaml``, with a tolerance and a verdict, so that a
finger that cannot reproduce people's thresholds is seen to fail.

The skin (continuous stimuli: gratings, gaps, probes, dots)
    A relief (mm, pressed flat on the pad) is spread by the skin's Gaussian low-pass
    (``skin_sd_mm``) and read by receptors on a square lattice (``receptor_pitch_mm``) inside
    the round contact patch (``patch_mm``), each with Gaussian noise ``noise_mm``. The
    stimulus lands at an unknown position relative to the lattice (uniform over one lattice
    cell; gratings over one period), which the observers must discount. A groove is felt as
    deep as the pad enters it, in proportion to its width (:func:`groove_depth_mm`).
Pins (heights, shapes, braille)
    The project's pin percept and its two label observers (:mod:`semsynth.tactile.legibility`):
    the same code that ranks label sets is the code validated here.
Observers
    ``ideal``: Bayes-optimal under that noise, the nuisance position summed out over a grid
    of candidate positions (Monte Carlo trials). ``loomis``: :mod:`semsynth.tactile.loomis`
    (compression, best-alignment template match, Luce choice; trials drawn from its choice
    probabilities).
Procedures
    One-interval two-alternative orientation judgements of square-wave gratings of the JVP
    dome widths, threshold at 75 % from a maximum-likelihood Weibull fit; yes/no gap,
    two-point and dot detection with d' = z(H) - z(F), threshold where d' = 1.35 (P = 0.75
    unbiased, the criterion Johnson & Phillips and Johansson & LaMotte use); absolute
    identification of N pin heights (a level counts as told apart at >= 70 % correct, the
    follow-up study's criterion); identification of six shapes and of braille letters,
    scanned as the studies' readers explored them (:func:`scan_path`: each pin averaged over
    the readings the moving finger collects), shapes over a range of exploration lengths.
Every run is seeded: the same finger, observer and seed give the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri

from semsynth.errors import InputError
from semsynth.io.yamlio import parse_yaml
from semsynth.tactile.touch import FingerModel

OBSERVERS = ("ideal", "loomis")
DPRIME_THRESHOLD = 1.35  # P = 0.75 correct in an unbiased yes/no task: Phi(1.35 / 2)
EXPERIMENTS = ("grating_orientation", "gap_detection", "two_point", "dot_height", "height_levels", "shapes",
               "braille")
SHAPES = ("square", "triangle", "inverted_triangle", "circle", "rhombus", "cross")
N_POSITIONS = 8  # nuisance grid per lattice axis (gratings: phases per period)
# Exploration lengths of the shapes experiment, as fractions of the full scan (log-spaced, a
# factor 2 apart): from about one reading per pin in six to the full scan's 6-14 per pin.
SCAN_TIMES = tuple(float(t) for t in np.geomspace(1 / 64, 1.0, 7))


# ---------------------------------------------------------------------- human anchors
def human_anchor(name: str) -> dict[str, Any]:
    """The published anchor ``name`` (``semsynth/tactile/human/<name>.yaml``)."""
    f = resources.files("semsynth.tactile.human").joinpath(f"{name}.yaml")
    if not f.is_file():
        raise InputError(f"no human anchor {name!r} (known: {', '.join(EXPERIMENTS)})")
    data, _ = parse_yaml(f.read_text(encoding="utf-8"), f"semsynth/tactile/human/{name}.yaml")
    return data


def cite(anchor: dict[str, Any]) -> str:
    c = anchor["citation"]
    bits = [f"{c['authors']} ({c.get('year') or 'n.d.'}). {c['title']}. {c['journal']}"]
    if c.get("volume"):
        bits.append(f" {c['volume']}" + (f"({c['issue']})" if c.get("issue") else ""))
    if c.get("pages"):
        bits.append(f":{c['pages']}")
    if c.get("doi"):
        bits.append(f", doi:{c['doi']}")
    return "".join(bits) + "."


# ---------------------------------------------------------------------- the skin
def receptors(finger: FingerModel) -> np.ndarray:
    """(M, 2) receptor positions (mm, x along the finger's width, y along its length) in the patch."""
    rho = finger.receptor_pitch_mm
    k = int(math.floor(0.5 * finger.patch_mm / rho))
    g = np.arange(-k, k + 1) * rho
    xx, yy = np.meshgrid(g, g, indexing="ij")
    pts = np.stack([xx.ravel(), yy.ravel()], 1)
    return pts[np.hypot(pts[:, 0], pts[:, 1]) <= 0.5 * finger.patch_mm + 1e-9]


def _band(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, sd: float) -> np.ndarray:
    """Blurred indicator of the union of intervals [lo, hi) at points x (broadcast over the last axis)."""
    if sd <= 1e-9:
        return ((x[..., None] >= lo) & (x[..., None] < hi)).sum(-1).astype(float)
    return (ndtr((x[..., None] - lo) / sd) - ndtr((x[..., None] - hi) / sd)).sum(-1)


def _disc(dx: np.ndarray, dy: np.ndarray, radius: float, sd: float) -> np.ndarray:
    """Blurred indicator of a disc at offsets (dx, dy): P(a 2-D Gaussian at distance r falls in the disc)."""
    r = np.hypot(dx, dy)
    if sd <= 1e-9:
        return (r <= radius).astype(float)
    from scipy.stats import ncx2

    return ncx2.cdf((radius / sd) ** 2, 2, (r / sd) ** 2)


def grating(x: np.ndarray, width: float, phase: float, sd: float, reach: float) -> np.ndarray:
    """Square-wave grating (ridges ``width`` wide, grooves as wide) blurred, 1 where raised."""
    k = np.arange(-int(reach / (2 * width)) - 2, int(reach / (2 * width)) + 3)
    lo = phase + 2 * width * k
    return _band(x, lo, lo + width, sd)


def groove_depth_mm(width_mm: float, anchor: dict[str, Any]) -> float:
    """How deep the pressed pad enters a groove ``width_mm`` wide (mm).

    Why not one depth for every groove: skin is elastic, and a pad pressed on a surface bulges
    into an unsupported span by a depth that grows with the span (to first order in
    proportion to it, as a loaded elastic half-space over a slot), so wider grooves give a
    stronger, intensive cue as well as a spatial one (Gibson & Craig 2002, P&P 64:1095; Johnson
    & Phillips 1981 point at such a cue). A single assumed depth makes the signal grow only with
    the number of receptors over the groove (d' ~ sqrt(width)), which gave the gap function a
    quarter of people's slope and the grating function a ceiling at 0.86 correct.
    ``relief_per_width`` (mm of entry per mm of width, in the anchor file) is an assumption:
    its scale trades off exactly with ``noise_mm`` (only their ratio is measurable), the law's
    form (linear in width) is what predicts the slope."""
    return float(anchor["procedure"]["relief_per_width"]) * float(width_mm)


def _jitter_grid(span: float, n: int) -> np.ndarray:
    return (np.arange(n) + 0.5) / n * span - 0.5 * span


# ---------------------------------------------------------------------- observers on receptor vectors
@dataclass
class Hypotheses:
    """Noise-free receptor responses: ``vec`` (H, M), ``cls`` (H,) class of each, uniform within a class."""

    vec: np.ndarray
    cls: np.ndarray


def choose(hyp: Hypotheses, truth_vec: np.ndarray, truth_cls: np.ndarray, finger: FingerModel, observer: str,
           rng: np.random.Generator, n_classes: int) -> np.ndarray:
    """Confusion counts (n_classes, n_classes) over the trials whose noise-free responses are ``truth_vec``."""
    conf = np.zeros((n_classes, n_classes), dtype=np.int64)
    if observer == "ideal":
        sd = max(finger.noise_mm, 1e-9)
        obs = truth_vec + rng.normal(0.0, finger.noise_mm, size=truth_vec.shape)
        d2 = (obs ** 2).sum(1)[:, None] - 2 * obs @ hyp.vec.T + (hyp.vec ** 2).sum(1)[None, :]
        ll = -d2 / (2 * sd * sd)
        post = np.full((len(obs), n_classes), -np.inf)
        for j in range(n_classes):
            sel = hyp.cls == j
            if sel.any():
                v = ll[:, sel]
                mx = v.max(1, keepdims=True)
                post[:, j] = mx[:, 0] + np.log(np.exp(v - mx).mean(1))
        post += rng.uniform(0, 1e-9, size=post.shape)
        np.add.at(conf, (truth_cls, post.argmax(1)), 1)
        return conf
    from semsynth.tactile.loomis import GAMMA, luce_probabilities

    # the Loomis observer is deterministic given the stimulus: each trial draws its answer from
    # the Luce probabilities of the stimulus it was shown
    p = luce_probabilities(truth_vec, hyp.vec, hyp.cls, n_classes, max(finger.noise_mm, 1e-9) ** GAMMA)
    pick = (p.cumsum(1) < rng.random(len(p))[:, None]).sum(1).clip(0, n_classes - 1)
    np.add.at(conf, (truth_cls, pick), 1)
    return conf


def _check_observer(observer: str) -> None:
    if observer not in OBSERVERS:
        raise InputError(f"unknown observer {observer!r} (known: {', '.join(OBSERVERS)})")


def dprime(conf: np.ndarray) -> float:
    """d' = z(H) - z(F) of a 2 x 2 yes/no confusion (row 0 absent, row 1 present); rates kept off 0 and 1."""
    n0, n1 = conf[0].sum(), conf[1].sum()
    h = np.clip(conf[1, 1] / n1, 0.5 / n1, 1 - 0.5 / n1)
    f = np.clip(conf[0, 1] / n0, 0.5 / n0, 1 - 0.5 / n0)
    return float(ndtri(h) - ndtri(f))


def _first_crossing(x: Sequence[float], y: Sequence[float], level: float, log_x: bool = False) -> float:
    """x where y first rises through ``level`` (linear interpolation; in log x if asked); inf if never."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    xs = np.log(x) if log_x else x
    if y[0] >= level:
        return float(x[0])
    for i in range(1, len(x)):
        if y[i] >= level:
            t = (level - y[i - 1]) / max(y[i] - y[i - 1], 1e-12)
            v = xs[i - 1] + t * (xs[i] - xs[i - 1])
            return float(np.exp(v) if log_x else v)
    return math.inf


# ---------------------------------------------------------------------- experiments on the skin
def grating_orientation(finger: FingerModel, observer: str = "ideal", widths: Sequence[float] | None = None,
                        n_trials: int = 400, seed: int = 0) -> dict[str, Any]:
    """One-interval orientation judgement (grooves along or across) of square-wave gratings.

    Returns P(correct) per width and the 75 % threshold of a maximum-likelihood Weibull fit
    (guess rate 0.5), the procedure Van Boven & Johnson report."""
    _check_observer(observer)
    a = human_anchor("grating_orientation")
    widths = list(widths or a["procedure"]["widths_mm"])
    rng = np.random.default_rng(seed)
    rec = receptors(finger)
    reach = 0.5 * finger.patch_mm + 4 * finger.skin_sd_mm + 1.0
    pcs = []
    for w in widths:
        relief = groove_depth_mm(w, a)
        phases = (np.arange(N_POSITIONS) + 0.5) / N_POSITIONS * 2 * w
        hv = np.stack([relief * grating(rec[:, 0], w, ph, finger.skin_sd_mm, reach) for ph in phases])
        hh = np.stack([relief * grating(rec[:, 1], w, ph, finger.skin_sd_mm, reach) for ph in phases])
        hyp = Hypotheses(np.concatenate([hv, hh]), np.repeat([0, 1], len(phases)))
        cls = rng.integers(0, 2, size=n_trials)
        ph = rng.uniform(0, 2 * w, size=n_trials)
        axis = np.where(cls == 0, 0, 1)
        coord = rec[:, axis].T  # (n, M)
        truth = relief * _band(coord - ph[:, None], *_bars(w, reach + 2 * w), finger.skin_sd_mm)
        conf = choose(hyp, truth, cls, finger, observer, rng, 2)
        pcs.append(float(np.trace(conf) / conf.sum()))
    thr = weibull_threshold(widths, pcs, n_trials)
    return {"widths_mm": widths, "p_correct": pcs, "threshold_mm": thr, "n_trials": n_trials}


def _bars(width: float, reach: float) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(-int(reach / (2 * width)) - 2, int(reach / (2 * width)) + 3)
    lo = 2 * width * k
    return lo, lo + width


def weibull_threshold(x: Sequence[float], pc: Sequence[float], n: int, target: float = 0.75) -> float:
    """x at ``target`` correct of the ML Weibull fit P = 0.5 + 0.5 (1 - exp(-(x/a)^b)) (2AFC)."""
    from scipy.optimize import minimize

    x = np.asarray(x, float)
    k = np.rint(np.asarray(pc, float) * n)
    if k.max() < target * n and pc[-1] < target:
        return math.inf

    def nll(p):
        a, b = math.exp(min(p[0], 50.0)), math.exp(min(p[1], 5.0))  # bounded: the optimiser may wander
        with np.errstate(over="ignore", divide="ignore"):
            q = np.clip(0.5 + 0.5 * (1 - np.exp(-(x / a) ** b)), 1e-9, 1 - 1e-9)
        return -(k * np.log(q) + (n - k) * np.log(1 - q)).sum()

    a0 = _first_crossing(x, pc, target) if math.isfinite(_first_crossing(x, pc, target)) else float(np.median(x))
    best = min((minimize(nll, [math.log(max(a0, 1e-3)), math.log(b0)], method="Nelder-Mead",
                         options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 2000}) for b0 in (1.5, 3.0, 6.0)),
               key=lambda r: r.fun)
    a, b = math.exp(min(best.x[0], 50.0)), math.exp(min(best.x[1], 5.0))
    return float(a * (-math.log(1 - (target - 0.5) / 0.5)) ** (1 / b))


def _yes_no(finger: FingerModel, observer: str, absent: Callable[[np.ndarray], np.ndarray],
            present: Callable[[np.ndarray], np.ndarray], jitter_dims: int, n_trials: int,
            rng: np.random.Generator) -> np.ndarray:
    """2 x 2 confusion of a yes/no task: ``absent(offsets)`` / ``present(offsets)`` give (K, M)
    responses for stimulus offsets (K, 2) mm; the truth lands anywhere in one lattice cell."""
    rho = finger.receptor_pitch_mm
    g = _jitter_grid(rho, N_POSITIONS)
    if jitter_dims == 1:
        grid = np.stack([g, np.zeros_like(g)], 1)
    else:
        gx, gy = np.meshgrid(g, g, indexing="ij")
        grid = np.stack([gx.ravel(), gy.ravel()], 1)
    h0, h1 = absent(grid), present(grid)
    hyp = Hypotheses(np.concatenate([h0, h1]), np.repeat([0, 1], [len(h0), len(h1)]))
    cls = np.repeat([0, 1], n_trials)
    off = rng.uniform(-0.5 * rho, 0.5 * rho, size=(2 * n_trials, 2))
    if jitter_dims == 1:
        off[:, 1] = 0.0
    truth = np.where(cls[:, None] == 0, absent(off), present(off))
    return choose(hyp, truth, cls, finger, observer, rng, 2)


def gap_detection(finger: FingerModel, observer: str = "ideal", gaps: Sequence[float] | None = None,
                  n_trials: int = 400, seed: int = 0) -> dict[str, Any]:
    """Yes/no: a smooth raised surface against one crossed by a single groove of width g."""
    _check_observer(observer)
    a = human_anchor("gap_detection")
    gaps = list(gaps or a["procedure"]["gaps_mm"])
    rng = np.random.default_rng(seed)
    rec = receptors(finger)
    sd = finger.skin_sd_mm
    dps = []
    for g in gaps:
        dip = groove_depth_mm(g, a)  # the skin enters the gap this deep (the smooth surface is the zero)

        def smooth(off):
            return np.zeros((len(off), len(rec)))

        def gapped(off, g=g, dip=dip):
            x = rec[None, :, 0] - off[:, None, 0]
            return -dip * _band(x, np.array([-0.5 * g]), np.array([0.5 * g]), sd)

        dps.append(dprime(_yes_no(finger, observer, smooth, gapped, 1, n_trials, rng)))
    thr = _first_crossing(gaps, dps, DPRIME_THRESHOLD)
    above = [i for i, g in enumerate(gaps) if g > 0.7]
    slope, icpt = (float("nan"), float("nan"))
    if len(above) >= 2:
        k, c = np.polyfit(np.asarray(gaps)[above], np.asarray(dps)[above], 1)
        slope, icpt = float(k), float(-c / k) if k != 0 else float("nan")
    return {"gaps_mm": gaps, "dprime": dps, "threshold_mm": thr, "slope_per_mm": slope, "intercept_mm": icpt,
            "n_trials": n_trials}


def two_point(finger: FingerModel, observer: str = "ideal", separations: Sequence[float] | None = None,
              n_trials: int = 400, seed: int = 0) -> dict[str, Any]:
    """Yes/no: one blunt probe against two probes ``s`` apart along the finger."""
    _check_observer(observer)
    a = human_anchor("two_point")
    seps = list(separations or a["procedure"]["separations_mm"])
    relief = float(a["procedure"]["relief_mm"])
    rad = 0.5 * float(a["procedure"]["tip_diameter_mm"])
    rng = np.random.default_rng(seed)
    rec = receptors(finger)
    sd = finger.skin_sd_mm
    dps = []
    for s in seps:
        def one(off):
            return relief * _disc(rec[None, :, 0] - off[:, None, 0], rec[None, :, 1] - off[:, None, 1], rad, sd)

        def two(off, s=s):
            dx = rec[None, :, 0] - off[:, None, 0]
            dy = rec[None, :, 1] - off[:, None, 1]
            return relief * np.minimum(_disc(dx, dy - 0.5 * s, rad, sd) + _disc(dx, dy + 0.5 * s, rad, sd), 1.0)

        dps.append(dprime(_yes_no(finger, observer, one, two, 2, n_trials, rng)))
    return {"separations_mm": seps, "dprime": dps, "threshold_mm": _first_crossing(seps, dps, DPRIME_THRESHOLD),
            "n_trials": n_trials}


def dot_height(finger: FingerModel, observer: str = "ideal", width_mm: float | None = None,
               heights_um: Sequence[float] | None = None, n_trials: int = 400, seed: int = 0) -> dict[str, Any]:
    """Yes/no: a smooth plate against one with a single raised dot ``width_mm`` across."""
    _check_observer(observer)
    a = human_anchor("dot_height")
    w = float(width_mm if width_mm is not None else a["procedure"]["dot_width_mm"])
    hs = list(np.geomspace(0.5, 2000.0, 25) if heights_um is None else heights_um)
    rng = np.random.default_rng(seed)
    rec = receptors(finger)
    sd = finger.skin_sd_mm
    dps = []
    for h in hs:
        def flat(off):
            return np.zeros((len(off), len(rec)))

        def dot(off, h=h):
            return h * 1e-3 * _disc(rec[None, :, 0] - off[:, None, 0], rec[None, :, 1] - off[:, None, 1], 0.5 * w, sd)

        dps.append(dprime(_yes_no(finger, observer, flat, dot, 2, n_trials, rng)))
    return {"width_mm": w, "heights_um": [float(h) for h in hs], "dprime": dps,
            "threshold_um": _first_crossing(hs, dps, DPRIME_THRESHOLD, log_x=True), "n_trials": n_trials}


# ---------------------------------------------------------------------- heights
def _magnitude_sd(finger: FingerModel, pitch_mm: float, block_pins: int = 3) -> float:
    """Additive noise of the perceived height of a raised block: receptor noise pooled over the
    receptors under the block (a ``block_pins`` x ``block_pins`` square of pins)."""
    side = block_pins * pitch_mm
    n_rec = max(1.0, min(side, finger.patch_mm) ** 2 / finger.receptor_pitch_mm ** 2)
    return finger.noise_mm / math.sqrt(n_rec)


def level_identification(finger: FingerModel, heights_mm: Sequence[float], observer: str = "ideal",
                         n_trials: int = 400, seed: int = 0, pitch_mm: float = 2.5,
                         additive: bool = True) -> np.ndarray:
    """Confusion counts of absolutely identifying one raised square's height among ``heights_mm``.

    Perceived height m = h exp(gain_sd z) + e: a trial-to-trial gain (the magnitude noise that
    limits absolute judgements) and the receptors' additive noise pooled over the square.
    ``ideal`` picks the likeliest level (the density of m per level by Gauss-Hermite quadrature
    over the gain); ``loomis`` compares compressed magnitudes with compressed level templates
    and answers by the Luce rule, distances in units of the compressed magnitude's noise."""
    _check_observer(observer)
    rng = np.random.default_rng(seed)
    h = np.asarray(heights_mm, float)
    n = len(h)
    s_add = _magnitude_sd(finger, pitch_mm) if additive else 1e-9
    s_add = max(s_add, 1e-9)
    g = max(finger.gain_sd, 1e-9)
    true = np.repeat(np.arange(n), n_trials)
    m = h[true] * np.exp(g * rng.standard_normal(true.size)) + s_add * rng.standard_normal(true.size)
    conf = np.zeros((n, n), dtype=np.int64)
    if observer == "ideal":
        # p(m | level) = E_z N(m; h e^{g z}, s_add): a z grid on [-5, 5] whose spacing is added
        # to the kernel's width, so the sum stays a smooth density however small s_add is
        z = np.linspace(-5.0, 5.0, 201)
        dz = z[1] - z[0]
        wz = np.exp(-0.5 * z * z)
        wz /= wz.sum()
        mu = h[:, None] * np.exp(g * z[None, :])  # (n, Z)
        sk = np.sqrt(s_add ** 2 + (mu * g * dz) ** 2)
        ll = np.zeros((len(m), n))
        for j in range(n):  # one level at a time keeps memory at (trials, Z)
            e = -0.5 * ((m[:, None] - mu[j][None, :]) / sk[j][None, :]) ** 2 - np.log(sk[j])[None, :]
            mx = e.max(1, keepdims=True)
            ll[:, j] = mx[:, 0] + np.log((wz[None, :] * np.exp(e - mx)).sum(1))
        ll += rng.uniform(0, 1e-12, size=ll.shape)
        np.add.at(conf, (true, ll.argmax(1)), 1)
        return conf
    from semsynth.tactile.loomis import GAMMA, compress

    c, t = compress(m), compress(h)
    # noise of the compressed magnitude near each template: gain noise scales with it, additive does not
    noise = GAMMA * g * np.abs(t) + s_add ** GAMMA
    d = np.abs(c[:, None] - t[None, :]) / noise[None, :]
    p = np.exp(-(d - d.min(1, keepdims=True)))
    p /= p.sum(1, keepdims=True)
    pick = (p.cumsum(1) < rng.random(len(p))[:, None]).sum(1).clip(0, n - 1)
    np.add.at(conf, (true, pick), 1)
    return conf


def levels_told_apart(conf: np.ndarray, criterion: float = 0.7) -> int:
    """How many levels are identified at or above ``criterion`` correct."""
    acc = np.diag(conf) / np.maximum(conf.sum(1), 1)
    return int((acc >= criterion - 1e-12).sum())


def embosser_counts(gain_sd: float) -> tuple[int, int, list[int]]:
    """The two Kouroupetroglou anchors under a pure gain-noise ideal observer, in closed form:
    levels identified >= 50 % of 8 equal steps, >= 70 % of steps 1, 3, 5, 7, and which of those."""
    def acc(levels):
        lg = np.log(np.asarray(levels, float))
        b = np.concatenate([[-np.inf], 0.5 * (lg[1:] + lg[:-1]), [np.inf]])
        return ndtr((b[1:] - lg) / gain_sd) - ndtr((b[:-1] - lg) / gain_sd)

    a8 = acc(range(1, 9))
    four = [1, 3, 5, 7]
    a4 = acc(four)
    return int((a8 >= 0.5).sum()), int((a4 >= 0.7).sum()), [four[i] for i in np.flatnonzero(a4 >= 0.7)]


def height_levels(finger: FingerModel, devices: Sequence[str], observer: str = "ideal", n_trials: int = 400,
                  seed: int = 0) -> dict[str, Any]:
    """Per device preset: how many of its pin levels one raised 3 x 3 block's height tells apart."""
    from semsynth.information import information_transfer
    from semsynth.tactile.device import load_device

    out = {}
    crit = float(human_anchor("height_levels")["procedure"]["criterion"])
    for name in devices:
        spec = load_device(name)
        conf = level_identification(finger, spec.level_heights_mm, observer, n_trials, seed, spec.pitch_mm)
        it = information_transfer(conf, seed=seed)
        acc = (np.diag(conf) / conf.sum(1)).tolist()
        out[spec.name] = {"levels_mm": list(spec.level_heights_mm), "accuracy": acc,
                          "told_apart": levels_told_apart(conf, crit), "it_bits": it.to_dict(),
                          "equivalent_levels": round(2 ** it.bits, 2), "confusion": conf.tolist()}
    emb = embosser_counts(max(finger.gain_sd, 1e-9))
    return {"devices": out, "criterion": crit,
            "embosser": {"of8_above_50": emb[0], "of4_above_70": emb[1], "which_of4": emb[2]}}


# ---------------------------------------------------------------------- shapes and braille on pins
def shape_regions(x: np.ndarray, y: np.ndarray, cross_arm: float) -> dict[str, np.ndarray]:
    """The six shapes as regions of the box [-1, 1]^2 (x right, y towards the far side), each
    as large as the box allows, as the studies drew them at one size: the square fills the box,
    the circle is inscribed, the rhombus has its vertices at the sides' midpoints, the
    triangles are isosceles with the box's side as base (apex away from the reader; the
    inverted one towards it), the cross is a plus whose arms are ``cross_arm`` of the box wide.
    """
    inside = (np.abs(x) <= 1) & (np.abs(y) <= 1)
    return {
        "square": inside,
        "triangle": inside & (np.abs(x) <= (1 - y) / 2),
        "inverted_triangle": inside & (np.abs(x) <= (1 + y) / 2),
        "circle": x * x + y * y <= 1,
        "rhombus": np.abs(x) + np.abs(y) <= 1,
        # the box is 2 wide, so an arm cross_arm of its width wide reaches cross_arm either side
        "cross": inside & ((np.abs(x) <= cross_arm) | (np.abs(y) <= cross_arm)),
    }


def shape_patterns(size: int = 7, cross_arm: float = 1 / 3, supersample: int = 16) -> dict[str, dict[str, np.ndarray]]:
    """The six shapes in a ``size`` x ``size`` pin box, solid and outline (bool arrays; row 0
    is the far side).

    Rasterised by area coverage (a pin is raised when at least half of its cell, the
    ``pitch`` x ``pitch`` square around it, lies inside the shape; ``supersample`` points per
    axis measure it), not by sampling the pin centre: centre sampling lets the pin grid decide
    the cross's arm width and the rhombus's tips (a 3-pin arm in 7 pins is 3/7 of the box,
    not the shape's 1/3). The outline is the solid's boundary pins (a pin of the shape with a
    4-neighbour outside it): the same size, one pin wide (the device's thinnest line), empty
    inside, as Bellik & Clavel's best rendering."""
    sub = (np.arange(supersample) + 0.5) / supersample
    u = (np.arange(size)[:, None] + sub[None, :]).ravel() * (2.0 / size) - 1.0  # (size * supersample,)
    x = u[None, :]
    y = -u[:, None]  # row 0 at the far side
    solid = {}
    for k, region in shape_regions(x, y, cross_arm).items():
        cover = region.reshape(size, supersample, size, supersample).mean(axis=(1, 3))
        solid[k] = cover >= 0.5 - 1e-9
    out: dict[str, dict[str, np.ndarray]] = {"solid": {k: solid[k] for k in SHAPES}, "outline": {}}
    for k in SHAPES:
        p = np.pad(solid[k], 1)
        inner = p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]
        out["outline"][k] = solid[k] & ~inner
    return out


def shape_area_distances(cross_arm: float = 1 / 3, n: int = 800, equal_area: bool = False) -> dict[str, float]:
    """Area of the symmetric difference between the continuous shapes (box [-1, 1]^2, area 4),
    for every pair: what any observer matching relief templates measures once the pins are
    fine enough. For these six shapes it also equals the L1 distance between their row-width
    profiles (each row of every shape is one interval centred on the axis), so an observer
    that reads strokes' widths and not where each stroke lay measures the same distances.

    ``equal_area``: every shape scaled about its centroid to the inscribed circle's area (pi)
    instead of drawn in one box, the other way a study may have sized them (the sources do
    not say; docs/FINGER.md): the rhombus is then the square turned 45 degrees, so the circle
    is exactly as far from both."""
    if not equal_area:
        g = (np.arange(n) + 0.5) / n * 2 - 1
        reg = shape_regions(g[None, :], g[:, None], cross_arm)
        cell = (2.0 / n) ** 2
    else:
        half = 1.5  # the largest scaled shape (the rhombus, x sqrt(pi / 2) = 1.25) fits
        g = (np.arange(n) + 0.5) / n * 2 * half - half
        x, y = g[None, :], g[:, None]
        cell = (2 * half / n) ** 2
        reg = {}
        for k, r in shape_regions(x, y, cross_arm).items():
            s = math.sqrt(float(r.sum()) * cell / math.pi)  # x s shrinks the shape by 1 / s
            r = shape_regions(x * s, y * s, cross_arm)[k]
            cy = float((r * y).sum() / r.sum())  # centred on its centroid (the triangles')
            reg[k] = shape_regions(x * s, (y + cy) * s, cross_arm)[k]
    return {f"{a}-{b}": round(float((reg[a] ^ reg[b]).sum() * cell), 3)
            for i, a in enumerate(SHAPES) for b in SHAPES[i + 1:]}


def _pattern_set(name: str, patterns: dict[str, np.ndarray]):
    """A LabelSet whose labels are the given bool patterns (raised '#', else leave the field)."""
    from semsynth.tactile.labels import LEAVE, RAISE, Label, LabelSet

    h, w = next(iter(patterns.values())).shape
    labels = {k: Label(k, np.where(p, RAISE, LEAVE).astype(np.int8), ()) for k, p in patterns.items()}
    return LabelSet(name, f"psychophysics stimuli: {', '.join(patterns)}", "semsynth.tactile.psychophysics",
                    (h, w), labels)


def scan_path(finger: FingerModel, cell_pins: tuple[int, int], pitch_mm: float) -> np.ndarray:
    """(P, 2) finger-centre positions (x, y mm, from the cell's centre pin) of a scan over a cell.

    The procedure of the pattern studies: people stroke the stimulus (braille readers move
    the finger along the line; shapes are explored freely), they do not rest on it. The scan is
    horizontal strokes ``patch_mm / 2`` apart covering the cell's height (a braille cell, 5 mm
    between its outer dot rows, takes one stroke through its middle, as readers do; a 7 x 7 pin
    shape three), each from where the patch first touches the cell to where it leaves it,
    sampled every ``receptor_pitch_mm``: each sample brings a fresh receptor over each pin
    under the patch, one independent reading of it."""
    h, w = cell_pins
    extent = (h - 1) * pitch_mm
    n = max(1, math.ceil(extent / (0.5 * finger.patch_mm) - 1e-9))
    ys = (np.arange(n) - (n - 1) / 2) * (extent / n)
    half = 0.5 * (w - 1) * pitch_mm + 0.5 * finger.patch_mm
    k = int(math.floor(2 * half / finger.receptor_pitch_mm + 1e-9))
    xs = (np.arange(k + 1) - k / 2) * finger.receptor_pitch_mm  # symmetric about the cell
    return np.array([(x, y) for y in ys for x in xs])


def scan_looks(finger: FingerModel, pitch_mm: float, offsets: np.ndarray, path: np.ndarray) -> np.ndarray:
    """(m,) how many path samples had each (drow, dcol) offset under the patch: the pin-aligned
    patch of :func:`semsynth.tactile.touch.feel_batch` (centre snapped to the pin whose cell holds
    the point, the pins within ``patch_mm / 2`` of it), moved along ``path``."""
    patch = finger.offsets(pitch_mm)[finger.patch_mask(pitch_mm).ravel()]
    # the centre pin's cell is [-pitch/2, pitch/2): snap as feel does (floor of the pin coordinate)
    rows = np.floor(path[:, 1] / pitch_mm + 0.5).astype(int)
    cols = np.floor(path[:, 0] / pitch_mm + 0.5).astype(int)
    felt = {}
    for r, c in zip(rows, cols, strict=True):
        for dr, dc in patch:
            key = (int(r + dr), int(c + dc))
            felt[key] = felt.get(key, 0) + 1
    return np.array([felt.get((int(a), int(b)), 0) for a, b in offsets], float)


def pattern_identification(patterns: dict[str, np.ndarray], device: str, finger: FingerModel, observer: str,
                           n_trials: int, seed: int, name: str = "patterns", scan: bool = True,
                           scan_time: float = 1.0) -> np.ndarray:
    """Confusion counts of identifying ``patterns`` explored on ``device``: the legibility
    observers' explored window (the whole cell plus a one-pin border), read along a scan
    (:func:`scan_path`: each pin averaged over the readings the moving finger collected) or,
    with ``scan=False``, with one reading per pin. ``scan_time`` scales the readings collected
    (0.25: a quarter of the scan's independent readings, as a stroke four times faster)."""
    import itertools

    from semsynth.tactile.device import load_device
    from semsynth.tactile.legibility import OBSERVERS as LOBS
    from semsynth.tactile.legibility import label_windows

    spec = load_device(device)
    ls = _pattern_set(name, patterns)
    win = label_windows(ls, spec, finger)
    h, w = ls.cell_size
    dr = np.arange(-(h // 2) - 1, h - h // 2 + 1)
    dc = np.arange(-(w // 2) - 1, w - w // 2 + 1)
    off = np.array(list(itertools.product(dr, dc)), dtype=int)
    looks = None
    if scan:
        looks = scan_time * scan_looks(finger, spec.pitch_mm, off, scan_path(finger, (h, w), spec.pitch_mm))
    return LOBS[observer](win, off, finger, spec.pitch_mm, n_trials, np.random.default_rng(seed), looks=looks)


def braille_patterns() -> dict[str, np.ndarray]:
    """The 26 letters a-z as 3 x 2 six-dot cells (dots 1-3 left column top to bottom, 4-6 right)."""
    dots = {"a": "1", "b": "12", "c": "14", "d": "145", "e": "15", "f": "124", "g": "1245", "h": "125",
            "i": "24", "j": "245"}
    for i, ch in enumerate("klmnopqrst"):
        dots[ch] = dots["abcdefghij"[i]] + "3"
    for ch, base in zip("uvxyz", "abcde", strict=True):
        dots[ch] = dots[base] + "36"
    dots["w"] = "2456"
    pos = {"1": (0, 0), "2": (1, 0), "3": (2, 0), "4": (0, 1), "5": (1, 1), "6": (2, 1)}
    out = {}
    for ch in sorted(dots):
        p = np.zeros((3, 2), bool)
        for d in dots[ch]:
            p[pos[d]] = True
        out[ch] = p
    return out


# ---------------------------------------------------------------------- the whole battery
@dataclass
class Entry:
    name: str
    measure: str
    model: Any
    human: Any
    tolerance: Any
    ok: bool
    source: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "measure": self.measure, "model": self.model, "human": self.human,
                "tolerance": self.tolerance, "ok": bool(self.ok), "source": self.source}


def _rel_ok(model: float, human: float, tol: float) -> bool:
    return math.isfinite(model) and abs(model - human) <= tol * human


def _round(v: float, nd: int = 4):
    return round(float(v), nd) if math.isfinite(v) else None


def run_battery(finger: FingerModel | None = None, observer: str = "ideal", devices: Sequence[str] | None = None,
                n_trials: int = 400, seed: int = 0, experiments: Sequence[str] = EXPERIMENTS,
                progress: bool = False) -> dict[str, Any]:
    """Every experiment; returns ``{"experiments": [...], "shapes": {...}, "details": {...}}``."""
    from semsynth.tactile.device import available_devices

    _check_observer(observer)
    for e in experiments:
        if e not in EXPERIMENTS:
            raise InputError(f"unknown experiment {e!r} (known: {', '.join(EXPERIMENTS)})")
    finger = finger or FingerModel()
    devices = list(devices or available_devices())
    entries: list[Entry] = []
    details: dict[str, Any] = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(experiments), desc="psychophysics", unit="experiment", leave=False)

    def tick():
        if bar is not None:
            bar.update(1)

    if "grating_orientation" in experiments:
        a = human_anchor("grating_orientation")
        r = grating_orientation(finger, observer, n_trials=n_trials, seed=seed)
        details["grating_orientation"] = r
        entries.append(Entry("grating_orientation", "threshold_mm (75 % correct)", _round(r["threshold_mm"]),
                             a["human"], a["tolerance"], _rel_ok(r["threshold_mm"], a["human"], a["tolerance"]),
                             cite(a)))
        tick()
    if "gap_detection" in experiments:
        a = human_anchor("gap_detection")
        r = gap_detection(finger, observer, n_trials=n_trials, seed=seed)
        details["gap_detection"] = r
        entries.append(Entry("gap_detection", "threshold_mm (d' = 1.35)", _round(r["threshold_mm"]), a["human"],
                             a["tolerance"], _rel_ok(r["threshold_mm"], a["human"], a["tolerance"]), cite(a)))
        entries.append(Entry("gap_detection", "slope_per_mm (d' per mm above 0.7 mm)", _round(r["slope_per_mm"]),
                             a["slope_per_mm"], 0.5, _rel_ok(r["slope_per_mm"], a["slope_per_mm"], 0.5), cite(a)))
        tick()
    if "two_point" in experiments:
        a = human_anchor("two_point")
        r = two_point(finger, observer, n_trials=n_trials, seed=seed)
        details["two_point"] = r
        entries.append(Entry("two_point", "threshold_mm (d' = 1.35; weak anchor, not fitted)",
                             _round(r["threshold_mm"]), a["human"], a["tolerance"],
                             _rel_ok(r["threshold_mm"], a["human"], a["tolerance"]), cite(a)))
        tick()
    if "dot_height" in experiments:
        a = human_anchor("dot_height")
        r = dot_height(finger, observer, n_trials=n_trials, seed=seed)
        details["dot_height"] = r
        entries.append(Entry("dot_height", "threshold_um, 602 um dot (static model vs active touch; not fitted)",
                             _round(r["threshold_um"], 3), a["human"], a["tolerance"],
                             _rel_ok(r["threshold_um"], a["human"], a["tolerance"]), cite(a)))
        tick()
    if "height_levels" in experiments:
        a = human_anchor("height_levels")
        r = height_levels(finger, devices, observer, n_trials=n_trials, seed=seed)
        details["height_levels"] = r
        details["height_classes"] = height_class_reading(finger, devices, observer, n_trials, seed)
        emb = r["embosser"]
        entries.append(Entry("height_levels", "embosser: levels >= 50 % of 8 equal steps", emb["of8_above_50"],
                             2, a["tolerance"], abs(emb["of8_above_50"] - 2) <= a["tolerance"], cite(a)))
        entries.append(Entry("height_levels", "embosser: levels >= 70 % of steps 1, 3, 5, 7", emb["of4_above_70"],
                             2, a["tolerance"], abs(emb["of4_above_70"] - 2) <= a["tolerance"], cite(a)))
        for dev, v in r["devices"].items():
            n = len(v["levels_mm"])
            # people tell about 2 raised heights apart; a device's levels cannot count for more than
            # that plus the flat level, so the verdict is "at most 3"
            entries.append(Entry("height_levels", f"{dev}: levels told apart (>= 70 %) of {n}", v["told_apart"],
                                 f"<= {min(3, n)}", 0, v["told_apart"] <= min(3, n), cite(a)))
        tick()
    shapes_block: dict[str, Any] = {}
    if "shapes" in experiments:
        a = human_anchor("shapes")
        sh = shapes_experiment(finger, devices, observer, n_trials, seed)
        details["shapes"] = sh["details"]
        shapes_block = {"accuracy": sh["accuracy"], "confusion": sh["confusion"]}
        for f in sh["findings"]:
            entries.append(Entry("shapes", f["measure"], f["model"], f["human"], 0, f["ok"], cite(a)))
        tick()
    if "braille" in experiments:
        a = human_anchor("braille")
        dev = a["procedure"]["device"]
        pats = braille_patterns()
        # 26 letters: a quarter of the per-level trials each keeps the experiment's cost in line
        conf = pattern_identification(pats, dev, finger, observer, max(n_trials // 4, 20), seed, "braille")
        acc = float(np.trace(conf) / conf.sum())
        details["braille"] = {"device": dev, "accuracy": acc, "letters": list(pats), "confusion": conf.tolist()}
        entries.append(Entry("braille", f"accuracy, one letter explored on {dev}", _round(acc, 3), a["human"],
                             a["tolerance"], abs(acc - a["human"]) <= a["tolerance"], cite(a)))
        tick()
    if bar is not None:
        bar.close()
    return {"experiments": [e.to_dict() for e in entries], "shapes": shapes_block,
            "observer": observer, "finger": finger.to_dict(), "n_trials": n_trials, "seed": seed,
            "details": details}


def shape_cosines(cross_arm: float = 1 / 3, n: int = 800) -> dict[str, float]:
    """Cosine similarity (overlap / sqrt(area x area)) between the continuous shapes: the
    distances of a template matcher that discounts the overall pressure (a gain it cannot
    know, as ``gain_sd`` says people cannot), instead of comparing raw relief."""
    g = (np.arange(n) + 0.5) / n * 2 - 1
    reg = shape_regions(g[None, :], g[:, None], cross_arm)
    return {f"{a}-{b}": round(float((reg[a] & reg[b]).sum() / math.sqrt(reg[a].sum() * reg[b].sum())), 3)
            for i, a in enumerate(SHAPES) for b in SHAPES[i + 1:]}


EASY_SHAPES = ("square", "triangle", "inverted_triangle")  # Tu, Liao et al.: identified better than
HARD_SHAPES = ("circle", "rhombus", "cross")


def _most_confused(p: np.ndarray, shape: str) -> str:
    i = SHAPES.index(shape)
    row = p[i].copy()
    row[i] = -1
    return SHAPES[int(row.argmax())]


def _shape_findings(conf: np.ndarray, per_dev: dict[str, dict[str, np.ndarray]], binary: Sequence[str]):
    """The human findings checked on a pooled confusion (counts) and per-device solid/outline
    confusions; returns (findings, accuracy by shape, row-normalised confusion)."""
    p = conf / np.maximum(conf.sum(1, keepdims=True), 1)
    acc = {s: round(float(p[i, i]), 4) for i, s in enumerate(SHAPES)}
    gap = min(acc[e] for e in EASY_SHAPES) - max(acc[h] for h in HARD_SHAPES)
    findings = [
        {"measure": "min accuracy of square/triangles minus max of circle/rhombus/cross", "model": round(gap, 4),
         "human": "> 0", "ok": gap > 0},
        {"measure": "circle's most frequent confusion", "model": _most_confused(p, "circle"), "human": "rhombus",
         "ok": _most_confused(p, "circle") == "rhombus"},
        {"measure": "rhombus's most frequent confusion", "model": _most_confused(p, "rhombus"), "human": "circle",
         "ok": _most_confused(p, "rhombus") == "circle"},
    ]
    for dev in binary:
        acc_of = {k: float(np.trace(c) / c.sum()) for k, c in per_dev[dev].items()}
        d = acc_of["outline"] - acc_of["solid"]
        findings.append({"measure": f"{dev}: outline accuracy minus solid", "model": round(d, 4), "human": "> 0",
                         "ok": d > 0})
    return findings, acc, p


def shapes_experiment(finger: FingerModel, devices: Sequence[str], observer: str, n_trials: int,
                      seed: int, sizes: Sequence[int] | None = None) -> dict[str, Any]:
    """The six shapes, solid and outline, on every device and at every plausible size; findings
    checked on the pooled confusion (solid + outline, all sizes) of the binary devices, where
    the human studies' raised dots are, and reported per size in ``details["sizes"]``.

    Sizes: the studies' shapes' size is not in our sources, so the experiment does not choose
    one; it runs every size of the anchor's ``procedure.shape_pins`` (7 to 13 pins, 17.5 to
    32.5 mm at 2.5 mm pitch: all above the APH guideline's 1/2 inch minimum side, see
    ``shapes.yaml``) and pools them, and each size gets its own seeds. Each shape is scanned
    (:func:`scan_path`) for a range of exploration lengths, ``SCAN_TIMES`` (from 1/64 of the
    full scan to all of it, log-spaced), and the confusions are pooled over them: with the
    full scan both observers name every shape (a ceiling that hides any ordering), so the
    measure is how early a shape is named, the accuracy averaged over exploration lengths.
    This is what Bellik & Clavel measured (shapes recognised faster) and bounds the accuracy
    Tu, Liao et al. report."""
    from semsynth.tactile.device import load_device

    proc = human_anchor("shapes")["procedure"]
    sizes = [int(v) for v in (sizes or proc["shape_pins"])]
    arm = float(proc["cross_arm"])
    specs = [load_device(d) for d in devices]
    binary = [s.name for s in specs if s.binary]
    pool_devs = binary or [s.name for s in specs]  # no binary device asked for: pool over all
    zero = np.zeros((len(SHAPES), len(SHAPES)))
    per_all = {s.name: {k: zero.copy() for k in ("solid", "outline")} for s in specs}
    by_size = {}
    for si, size in enumerate(sizes):
        pats = shape_patterns(size, arm)
        per = {s.name: {} for s in specs}
        for dev, spec in zip(devices, specs, strict=True):
            for ki, kind in enumerate(("solid", "outline")):
                # each (size, kind, exploration length) its own stream: no two cells share noise
                conf = sum(pattern_identification(pats[kind], dev, finger, observer, n_trials,
                                                  seed + 1000 * si + 100 * ki + i, f"shapes_{kind}", scan_time=t)
                           for i, t in enumerate(SCAN_TIMES))
                per[spec.name][kind] = conf
                per_all[spec.name][kind] += conf
        pooled = sum(per[d][k] for d in pool_devs for k in ("solid", "outline"))
        f, acc, _ = _shape_findings(pooled, per, binary)
        by_size[str(size)] = {"accuracy": acc, "findings": f,
                              "devices": {d: {k: round(float(np.trace(c) / c.sum()), 4) for k, c in v.items()}
                                          for d, v in per.items()}}
    pooled = sum(per_all[d][k] for d in pool_devs for k in ("solid", "outline"))
    findings, acc, p = _shape_findings(pooled, per_all, binary)
    confusion = {s: {t: round(float(p[i, j]), 4) for j, t in enumerate(SHAPES)} for i, s in enumerate(SHAPES)}
    per_out = {d: {k: {"accuracy": float(np.trace(c) / c.sum()), "confusion": c.tolist()} for k, c in v.items()}
               for d, v in per_all.items()}
    return {"accuracy": acc, "confusion": confusion, "findings": findings,
            "details": {"devices": per_out, "pooled_over": pool_devs, "shape_pins": sizes, "cross_arm": arm,
                        "sizes": by_size, "scan_times": list(SCAN_TIMES),
                        "area_distances": shape_area_distances(arm), "cosines": shape_cosines(arm)}}


# ---------------------------------------------------------------------- fitting the finger
FIT_ANCHORS = ("grating_orientation", "gap_detection", "height_levels")


FIT_SEEDS = 3  # the cost averages the thresholds of this many seeds, so no fitted value rests on one


def _fit_cost(finger: FingerModel, n_trials: int, seed: int, n_seeds: int = 1) -> tuple[float, dict[str, float]]:
    """Squared log residuals of the grating and gap thresholds (median over ``n_seeds`` seeds)."""
    g = float(np.median([grating_orientation(finger, "ideal", n_trials=n_trials, seed=seed + k)["threshold_mm"]
                         for k in range(n_seeds)]))
    p = float(np.median([gap_detection(finger, "ideal", n_trials=n_trials, seed=seed + k)["threshold_mm"]
                         for k in range(n_seeds)]))
    hg = human_anchor("grating_orientation")["human"]
    hp = human_anchor("gap_detection")["human"]
    big = 25.0
    rg = math.log(g / hg) if math.isfinite(g) and g > 0 else big
    rp = math.log(p / hp) if math.isfinite(p) and p > 0 else big
    return rg * rg + rp * rp, {"grating_mm": g, "gap_mm": p}


def fit_gain_sd() -> tuple[float, tuple[float, float]]:
    """gain_sd from the two embosser anchors: the geometric middle of the range that gives
    exactly 2 of 8 levels >= 50 % and 2 +/- 1 of 4 >= 70 % (closed form, see
    :func:`embosser_counts`). No value gives exactly 2 of 4: a gain noise always favours the
    two end levels (the top has no neighbour above), where people found the two lowest best."""
    tol = int(human_anchor("height_levels")["tolerance"])
    grid = np.geomspace(0.01, 5.0, 3000)
    ok = [s for s in grid if embosser_counts(s)[0] == 2 and abs(embosser_counts(s)[1] - 2) <= tol]
    if not ok:
        raise RuntimeError("no gain_sd reproduces both embosser anchors")
    lo, hi = min(ok), max(ok)
    return float(math.sqrt(lo * hi)), (float(lo), float(hi))


def fit_finger(start: FingerModel | None = None, n_trials: int = 300, seed: int = 0,
               progress: bool = False, grid_points: int = 7, max_iter: int = 60,
               n_seeds: int = FIT_SEEDS) -> dict[str, Any]:
    """Fit ``skin_sd_mm`` and ``noise_mm`` to the grating and gap thresholds (ideal observer),
    ``gain_sd`` to the embosser height anchors; shapes and braille stay out (validation).

    A coarse log grid, then Nelder-Mead from its best point, all with common random numbers
    (seeds ``seed`` .. ``seed + FIT_SEEDS - 1``, thresholds their median), so the Monte Carlo
    cost is a deterministic function of the parameters and no fitted value rests on one seed. The
    derived thresholds (grating_mm, two_point_mm, height_jnd_mm) are then measured with the
    fitted finger and written beside the parameters."""
    from scipy.optimize import minimize

    start = start or FingerModel()
    sds = np.geomspace(0.15, 1.5, grid_points)
    noises = np.geomspace(0.03, 1.5, grid_points)
    pts = [(a, b) for a in sds for b in noises]
    it = pts
    if progress:
        from tqdm import tqdm

        it = tqdm(pts, desc="fit grid", unit="finger", leave=False)
    grid = [(_fit_cost(replace(start, skin_sd_mm=float(a), noise_mm=float(b)), n_trials, seed, n_seeds)[0], a, b)
            for a, b in it]
    c0, a0, b0 = min(grid)

    def cost(p):
        return _fit_cost(replace(start, skin_sd_mm=float(math.exp(p[0])), noise_mm=float(math.exp(p[1]))),
                         n_trials, seed, n_seeds)[0]

    res = minimize(cost, [math.log(a0), math.log(b0)], method="Nelder-Mead",
                   options={"xatol": 0.01, "fatol": 1e-5, "maxiter": max_iter})
    sd, noise = float(math.exp(res.x[0])), float(math.exp(res.x[1]))
    gain, gain_range = fit_gain_sd()
    fitted = replace(start, skin_sd_mm=round(sd, 4), noise_mm=round(noise, 4), gain_sd=round(gain, 4))
    _, got = _fit_cost(fitted, n_trials, seed, n_seeds)
    tp = two_point(fitted, "ideal", n_trials=n_trials, seed=seed)["threshold_mm"]
    jnd = dot_height(fitted, "ideal", width_mm=1.3, n_trials=n_trials, seed=seed)["threshold_um"] * 1e-3
    fitted = replace(fitted, grating_mm=round(got["grating_mm"], 3),
                     two_point_mm=round(tp, 3) if math.isfinite(tp) else fitted.two_point_mm,
                     height_jnd_mm=round(jnd, 4) if math.isfinite(jnd) else fitted.height_jnd_mm)
    hg = human_anchor("grating_orientation")["human"]
    hp = human_anchor("gap_detection")["human"]
    residuals = {
        "grating_orientation_mm": {"model": round(got["grating_mm"], 4), "human": hg,
                                   "relative": round(got["grating_mm"] / hg - 1, 4)},
        "gap_detection_mm": {"model": round(got["gap_mm"], 4), "human": hp, "relative": round(got["gap_mm"] / hp - 1, 4)},
        "embosser_counts": dict(zip(("of8_above_50", "of4_above_70"), embosser_counts(gain)[:2], strict=True)),
    }
    return {"finger": fitted, "residuals": residuals, "cost": float(res.fun), "grid_best": float(c0),
            "gain_sd_range": [round(v, 4) for v in gain_range], "n_trials": n_trials, "seed": seed,
            "n_seeds": n_seeds,
            "anchors": list(FIT_ANCHORS)}


# ---------------------------------------------------------------------- figures and files
def _plot_curves(details: dict[str, Any], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from semsynth.io.fileio import atomic_write

    panels = [k for k in ("grating_orientation", "gap_detection", "two_point", "dot_height", "height_levels")
              if k in details]
    if not panels:
        return
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.2), squeeze=False)
    for ax, k in zip(axes[0], panels, strict=True):
        d = details[k]
        if k == "grating_orientation":
            a = human_anchor(k)
            ax.semilogx(d["widths_mm"], d["p_correct"], "o-", label="model")
            ax.plot([a["human"]], [0.75], "r*", ms=12, label="human threshold")
            ax.axhline(0.75, color="grey", lw=0.5)
            ax.set_xticks(d["widths_mm"], [f"{w:g}" for w in d["widths_mm"]], fontsize=6)
            ax.minorticks_off()
            ax.set_xlabel("groove width (mm)")
            ax.set_ylabel("P(correct)")
        elif k == "gap_detection":
            a = human_anchor(k)
            g = np.asarray(d["gaps_mm"])
            ax.plot(g, d["dprime"], "o-", label="model")
            hx = np.linspace(0.2, g.max(), 50)
            hy = np.where(hx > 0.7, a["slope_per_mm"] * (hx - a["intercept_mm"]), a["floor_dprime"])
            ax.plot(hx, hy, "r--", label="human d'")
            ax.plot([a["human"]], [DPRIME_THRESHOLD], "r*", ms=12)
            ax.set_xlabel("gap (mm)")
            ax.set_ylabel("d'")
        elif k == "two_point":
            a = human_anchor(k)
            ax.plot(d["separations_mm"], d["dprime"], "o-", label="model")
            ax.plot([a["human"]], [DPRIME_THRESHOLD], "r*", ms=12, label="human threshold")
            ax.set_xlabel("separation (mm)")
            ax.set_ylabel("d'")
        elif k == "dot_height":
            a = human_anchor(k)
            ax.semilogx(d["heights_um"], d["dprime"], "o-", label="model (static)")
            ax.plot([a["human"]], [DPRIME_THRESHOLD], "r*", ms=12, label="human (active)")
            ax.set_xlabel(f"dot height (um), {d['width_mm'] * 1000:.0f} um dot")
            ax.set_ylabel("d'")
        else:
            devs = d["devices"]
            for name, v in devs.items():
                ax.plot(range(len(v["accuracy"])), v["accuracy"], "o-", label=name)
            ax.axhline(d["criterion"], color="grey", lw=0.5)
            ax.set_xlabel("pin level")
            ax.set_ylabel("P(level identified)")
        ax.axhline(DPRIME_THRESHOLD if k in ("gap_detection", "two_point", "dot_height") else 0.5, color="grey",
                   lw=0.3, ls=":")
        ax.set_title(k.replace("_", " "), fontsize=9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=90))
    plt.close(fig)


def write_outputs(result: dict[str, Any], out) -> dict[str, str]:
    """psychophysics.json, curves.png, shapes_confusion.png in ``out``."""
    from pathlib import Path

    from semsynth.io.fileio import ensure_dir, write_json
    from semsynth.tactile.legibility import render_confusion_png

    out = ensure_dir(Path(out))
    files = {"psychophysics.json": str(write_json(out / "psychophysics.json", result))}
    _plot_curves(result.get("details", {}), out / "curves.png")
    if (out / "curves.png").exists():
        files["curves.png"] = str(out / "curves.png")
    if result.get("shapes"):
        conf = np.array([[result["shapes"]["confusion"][a][b] for b in SHAPES] for a in SHAPES])
        render_confusion_png(conf * 1000, list(SHAPES), out / "shapes_confusion.png",
                             f"six shapes (solid + outline, binary devices), {result['observer']} observer")
        files["shapes_confusion.png"] = str(out / "shapes_confusion.png")
    return files


def format_table(result: dict[str, Any]) -> str:
    """Model beside human, one line per measure."""
    head = f"{'experiment':<20}{'measure':<58}{'model':>10}{'human':>10}{'tol':>6}  verdict"
    lines = [head, "-" * len(head)]
    for e in result["experiments"]:
        m = e["model"]
        ms = "-" if m is None else (f"{m:.3f}" if isinstance(m, float) else str(m))
        hs = f"{e['human']:.3f}" if isinstance(e["human"], float) else str(e["human"])
        lines.append(f"{e['name']:<20}{e['measure'][:57]:<58}{ms:>10}{hs:>10}{e['tolerance']!s:>6}  "
                     f"{'ok' if e['ok'] else 'FAIL'}")
    return "\n".join(lines)


def finger_yaml(fit: dict[str, Any]) -> str:
    """The fitted finger as a finger file (fields of FingerModel), with how it was made."""
    f = fit["finger"]
    res = fit["residuals"]
    head = ["# Finger fitted by `semsynth psychophysics --fit` to human threshold anchors",
            "# (semsynth/tactile/human/*.yaml): skin_sd_mm and noise_mm to the grating orientation",
            "# (Van Boven & Johnson 1994) and gap detection (Johnson & Phillips 1981) thresholds under",
            "# the ideal observer; gain_sd to the embosser height anchors (Kouroupetroglou et al. 2016).",
            "# Shapes and braille are not used (validation). grating_mm, two_point_mm and height_jnd_mm",
            "# are the fitted finger's own measured thresholds.",
            f"# n_trials {fit['n_trials']} per stimulus level, median of seeds {fit['seed']}.."
            f"{fit['seed'] + fit['n_seeds'] - 1}; residuals: grating "
            f"{res['grating_orientation_mm']['relative']:+.1%}, gap {res['gap_detection_mm']['relative']:+.1%}; "
            f"gain_sd range {fit['gain_sd_range']}."]
    body = [f"{k}: {v}" for k, v in f.to_dict().items()]
    return "\n".join(head + body) + "\n"


def height_class_reading(finger: FingerModel, devices: Sequence[str], observer: str = "ideal",
                         n_trials: int = 400, seed: int = 0, label_set: str = "distinct5") -> dict[str, Any]:
    """How well the paper's three height classes are read, coded as label levels 3/4/5 against
    the "frame" coding (a ring around the cell, :func:`semsynth.tactile.labels.frame_stamp`).

    Levels: absolute identification of the three label heights the device shows (after its
    level map). Frame: identification of the three rings around one label, explored."""
    from semsynth.tactile.device import level_map, load_device
    from semsynth.tactile.labels import RAISE, frame_stamp, load_label_set

    lab = next(iter(load_label_set(label_set).labels.values()))
    rings = {f"class{k}": frame_stamp(lab.render(RAISE), k) != -1 for k in range(3)}
    out = {}
    for name in devices:
        spec = load_device(name)
        table = level_map(spec.n_levels)
        hs = [spec.level_heights_mm[int(table[lv])] for lv in (3, 4, 5)]
        c_lv = level_identification(finger, hs, observer, n_trials, seed, spec.pitch_mm)
        c_fr = pattern_identification(rings, name, finger, observer, n_trials, seed, "frames")
        out[spec.name] = {"levels_accuracy": round(float(np.trace(c_lv) / c_lv.sum()), 4),
                          "frame_accuracy": round(float(np.trace(c_fr) / c_fr.sum()), 4)}
    return out


def shapes_robustness(finger: FingerModel | None = None, observers: Sequence[str] = OBSERVERS,
                      seeds: Sequence[int] = (0, 1, 2), devices: Sequence[str] | None = None,
                      n_trials: int = 400) -> str:
    """A markdown table of the shape findings per observer, seed and size (and pooled), so that
    no finding is read off one size or one seed (docs/FINGER.md; run as
    ``python -m semsynth.tactile.psychophysics``)."""
    from semsynth.tactile.device import available_devices

    finger = finger or FingerModel()
    devices = list(devices or available_devices())
    head = ("| observer | seed | size (pins) | easy - hard | circle's confusion | rhombus's confusion "
            "| outline - solid (binary devices) |")
    lines = [head, "|" + "---|" * 7]

    def row(obs, seed, size, findings):
        gap, circ, rho, *outl = (f["model"] for f in findings)
        mark = lambda ok: "" if ok else " FAIL"  # noqa: E731
        oks = [f["ok"] for f in findings]
        lines.append(f"| {obs} | {seed} | {size} | {gap:+.4f}{mark(oks[0])} | {circ}{mark(oks[1])} "
                     f"| {rho}{mark(oks[2])} | {min(outl):+.4f} to {max(outl):+.4f}{mark(all(oks[3:]))} |")

    for obs in observers:
        for seed in seeds:
            r = shapes_experiment(finger, devices, obs, n_trials, seed)
            for size, v in r["details"]["sizes"].items():
                row(obs, seed, size, v["findings"])
            row(obs, seed, "all, pooled", r["findings"])
    return "\n".join(lines)


if __name__ == "__main__":  # the shape-findings table of docs/FINGER.md
    print(shapes_robustness())
