"""Procedural furniture for the 14 fine classes the classifier knows (issue #3).

``generate(fine_class, rng, style=None)`` returns a :class:`trimesh.Trimesh` in the ground
frame (x right, y up, z forward, metres), standing on y = 0 and centred at x = z = 0, so
that the simulator can drop it into a scene with a translation and a yaw.

Every class has a handful of attributes (a chair's base, back and arms, say); a *style*
is one combination, written ``"sled/slatted/arms"``. Within a style the dimensions and
the small parts are drawn at random from real-world ranges. :data:`HELD_OUT` names, for
every class, the styles kept out of training: the test set is made of them only, which
measures how the model copes with combinations it has never seen.
"""

from __future__ import annotations

import itertools

import numpy as np
import trimesh

from semsynth.classes import FINE_CLASSES
from semsynth.errors import InputError
from semsynth.learning.shapes import bathroom, beds, cabinets, seating, stairs, tables

_FAMILIES = (seating, beds, tables, cabinets, bathroom, stairs)
_GEN: dict = {}
for _module in _FAMILIES:
    _GEN.update(_module.GENERATORS)

assert set(_GEN) == set(FINE_CLASSES)


def _check(fine_class: str) -> None:
    if fine_class not in _GEN:
        raise InputError(f"unknown furniture class {fine_class!r} (known: {', '.join(FINE_CLASSES)})")


def attributes(fine_class: str) -> dict[str, list[str]]:
    """The attributes of a class and their values, e.g. {"base": ["four_legs", ...], ...}."""
    _check(fine_class)
    return {k: list(v) for k, v in _GEN[fine_class][0].items()}


def styles(fine_class: str) -> list[str]:
    """Every style of a class: one value per attribute joined by '/'."""
    attrs = attributes(fine_class)
    return ["/".join(combo) for combo in itertools.product(*attrs.values())]


# The commonest real-world kinds stay in training whatever the split: the shipped model
# must know a close-coupled floor toilet or a four-legged chair (the real frame's chair).
_ALWAYS_TRAIN: dict[str, tuple[str, ...]] = {
    "chair": ("four_legs/solid/none", "four_legs/slatted/none", "four_legs/open/none", "four_legs/solid/arms",
              "pedestal/solid/arms"),
    "bed": ("panel/none/box", "panel/none/legs", "panel/low/legs"),
    "sofa": ("straight/box/plinth", "straight/box/legs", "l_shaped/box/plinth"),
    "bench": ("none/legs/solid",),
    "stool": ("round/high/legs4", "square/low/legs4"),
    "table": ("rect/legs4", "round/pedestal", "round/legs4"),
    "desk": ("legs/none", "two_blocks/none", "block_legs/none"),
    "night_stand": ("drawers/plinth", "drawers/legs", "drawers/flush"),
    "dresser": ("drawers/plinth/plain", "drawers/legs/plain", "drawers/flush/plain"),
    "wardrobe": ("hinged/plinth/flat", "hinged/flush/flat", "sliding/flush/flat"),
    "bookshelf": ("closed/books/panels", "closed/empty/panels"),
    "bathtub": ("built_in/rect", "freestanding/oval"),
    "toilet": ("tank/floor/down", "tank/floor/up", "no_tank/floor/down"),
    "stairs": ("straight/closed/none", "straight/closed/one", "straight/open/one", "straight/open/none"),
}


def _held_out(fine_class: str) -> tuple[str, ...]:
    """About a quarter of the styles (at least one), chosen with a fixed seed such that every
    attribute value still occurs in some training style (so the test asks for unseen
    combinations, not for parts the generator never showed the model)."""
    all_styles = styles(fine_class)
    k = max(1, len(all_styles) // 4)
    candidates = [s for s in all_styles if s not in _ALWAYS_TRAIN[fine_class]]
    rng = np.random.default_rng(sum(map(ord, fine_class)))  # fixed: the split must never move
    for _ in range(1000):
        pick = tuple(sorted(rng.choice(candidates, size=k, replace=False).tolist()))
        train = [s.split("/") for s in all_styles if s not in pick]
        n_attr = len(train[0])
        if all({t[i] for t in train} == {s.split("/")[i] for s in all_styles} for i in range(n_attr)):
            return pick
    raise RuntimeError(f"no valid held-out split for {fine_class}")  # pragma: no cover


HELD_OUT: dict[str, tuple[str, ...]] = {c: _held_out(c) for c in FINE_CLASSES}


def train_styles(fine_class: str) -> list[str]:
    return [s for s in styles(fine_class) if s not in HELD_OUT[fine_class]]


def split_styles(fine: str, split: str) -> list[str]:
    """The furniture styles of one split of the room data (semsynth.sim.rooms): "test" the
    classifier's held-out styles (HELD_OUT); "val" about a fifth of the training styles
    (never the commonest kinds, _ALWAYS_TRAIN), fixed by a seed; "train" the rest."""
    train = train_styles(fine)
    if split == "test":
        return list(HELD_OUT[fine])
    spare = [s for s in train if s not in _ALWAYS_TRAIN[fine]]
    rng = np.random.default_rng(sum(map(ord, fine)) + 7)  # fixed: the split must never move
    val = sorted(rng.choice(spare, size=max(1, len(train) // 5), replace=False).tolist()) if spare else []
    if split == "val":
        return val or list(train)
    if split != "train":
        raise ValueError(f"unknown split {split!r} (train, val or test)")
    return [s for s in train if s not in val]


def generate(fine_class: str, rng: np.random.Generator, style: str | None = None) -> trimesh.Trimesh:
    """One random piece of furniture of ``fine_class`` (a style drawn at random if None).

    Ground frame, metres, standing on y = 0, bounding box centred at x = z = 0; the front
    (drawer fronts, a chair's seat edge) faces +z."""
    _check(fine_class)
    if style is None:
        style = str(rng.choice(styles(fine_class)))
    elif style not in styles(fine_class):
        raise InputError(f"unknown style {style!r} for {fine_class} (known: {', '.join(styles(fine_class))})")
    mesh = _GEN[fine_class][1](rng, style)
    mesh.metadata["fine_class"] = fine_class
    mesh.metadata["style"] = style
    return mesh


__all__ = [
    "FINE_CLASSES", "HELD_OUT", "attributes", "styles", "train_styles",
    "generate",
]
