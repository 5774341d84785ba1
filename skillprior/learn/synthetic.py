"""A built-in synthetic skill-learning problem that exercises the whole learning core.

A small world of box-shaped parts on a table: each scene has three objects (o1 held in the hand,
o2 and o3 on the table), each one part as a whole plus [2, 2, 0] labelled parts, so every skill
has M = 6 · (3 + 3 + 1) = 42 features per component.
A skill's demonstrator moves the hand to a goal that is a known linear function of a few part
features (its relevance rule) along a minimum-jerk path with a lift, recorded at 30 Hz. From the
demonstrations come the target shape parameters w̃ (DMP fit), the features φ and the meta
features ϕ (:mod:`skillprior.features`). A meta prior is fitted on earlier synthetic skills
(IRLS), SSVS selects features with the meta and with a uniform prior, and the meta-prior skill
is saved as a torch module. The Hydra app is :mod:`skillprior.apps.synthetic`.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from skillprior.dmp import fit_demonstrations
from skillprior.features import ObjectParts, meta_prior_pool, relevance_labels, segment_features
from skillprior.features import stack_demos as stack_feature_demos
from skillprior.names import COMPONENTS, WHOLE
from skillprior.prior import MetaPrior, UniformPrior, select_training_set
from skillprior.skill import Skill
from skillprior.ssvs import select_features

log = logging.getLogger(__name__)

PARTS_PER_OBJECT = (2, 2, 0)
"""Labelled (affordance) parts per object; every object is also one part as a whole."""
PART_NAMES = ((WHOLE, "grip", "bottom"), (WHOLE, "top", "side"), (WHOLE,))
"""Feature parts per object, the whole first (the features' part order)."""


@dataclass(frozen=True)
class SyntheticSkill:
    """Demos of one synthetic skill: Φ (M, N), meta (3, N, M, 8), w̃ (3, N, K+1), truth (3, M)."""

    rules: dict
    phi: np.ndarray
    meta: np.ndarray
    w_target: np.ndarray
    relevant: np.ndarray
    names: tuple


def _part_points(centre, half, rng, n=60):
    """Points on the surface of an axis-aligned box part."""
    u = rng.uniform(-1, 1, size=(n, 3))
    face = rng.integers(0, 3, size=n)
    u[np.arange(n), face] = np.sign(rng.normal(size=n))
    return centre + u * half


def _make_object(rng, n_parts):
    """An object of ``max(n_parts, 1)`` stacked box parts (object frame: bottom centre at the
    origin), labelled 0 … n_parts − 1; with ``n_parts = 0`` one unlabelled box (label −1)."""
    size = rng.uniform([0.05, 0.05, 0.04], [0.14, 0.14, 0.12])
    points, labels, z = [], [], 0.0
    n_boxes = max(n_parts, 1)
    for p in range(n_boxes):
        h = size[2] / n_boxes
        half = np.array([size[0] / 2 * (1 - 0.3 * p), size[1] / 2 * (1 - 0.3 * p), h / 2])
        points.append(_part_points(np.array([0.0, 0.0, z + h / 2]), half, rng))
        labels.append(np.full(len(points[-1]), p if n_parts else -1))
        z += h
    return np.concatenate(points), np.concatenate(labels)


def _pose(xyz, yaw, steps):
    q = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    return np.tile(np.concatenate([xyz, q]), (steps, 1))


def random_rules(rng) -> dict:
    """A placing-like relevance rule: the hand goes to a part of o2 or o3 (x, y its centre; z its
    top plus the held object's grip height)."""
    target = str(rng.choice(["o2", "o3"]))
    part = str(rng.choice(PART_NAMES[int(target[1]) - 1]))
    term = {"object": target, "part": part, "kind": "pos"}
    return {
        "x": [{**term, "axis": "x", "coef": 1.0}],
        "y": [{**term, "axis": "y", "coef": 1.0}],
        "z": [{**term, "axis": "z", "coef": 1.0},
              {"object": target, "part": part, "kind": "len", "axis": "z", "coef": 0.5},
              {"object": "o1", "part": "bottom", "kind": "len", "axis": "z", "coef": 1.0}],
    }


def _rule_value(rules, component, features, names):
    index = {n: i for i, n in enumerate(names)}
    total = 0.0
    for term in rules[component]:
        o = int(term["object"][1])
        p = PART_NAMES[o - 1].index(term["part"]) + 1  # the whole is feature part 1
        total += term["coef"] * features[index[f"{term['kind']}_o{o}_p{p}_{term['axis']}"]]
    return total


def make_skill_demos(rules, n_demos, rng, noise=0.003) -> SyntheticSkill:
    """Demonstrate one skill ``n_demos`` times in random scenes."""
    shapes = [_make_object(rng, n) for n in PARTS_PER_OBJECT]
    ts, ys, segments = [], [], []
    for _ in range(n_demos):
        duration = rng.uniform(2.0, 3.0)
        t = np.linspace(0.0, duration, int(np.ceil(duration * 30)) + 1)  # >= 30 Hz
        steps = len(t)
        hand0 = rng.normal([0.45, -0.15, 0.95], 0.04)
        grip = rng.normal([0.0, 0.0, -0.02], 0.01)  # held object's pose relative to the hand
        objects = [ObjectParts(_pose(hand0 + grip - [0, 0, 0.1], 0.0, steps), *shapes[0],
                               PARTS_PER_OBJECT[0])]
        for k, n_parts in ((1, PARTS_PER_OBJECT[1]), (2, PARTS_PER_OBJECT[2])):
            xyz = [rng.uniform(0.55, 0.85), rng.uniform(-0.35, 0.35), 0.65]
            objects.append(ObjectParts(_pose(xyz, rng.uniform(-0.4, 0.4), steps), *shapes[k],
                                       n_parts))
        hand = np.tile(hand0, (steps, 1))
        values, _, infos = segment_features(hand, objects, 0, 0)
        names = [i.name for i in infos]
        goal = hand0 + np.array([_rule_value(rules, c, values, names) for c in COMPONENTS])
        goal = goal + rng.normal(0.0, noise, 3)
        s = t / duration
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        path = hand0 + blend[:, None] * (goal - hand0)
        path[:, 2] += rng.uniform(0.04, 0.08) * np.sin(np.pi * blend)  # lift over the objects
        # the held object follows the hand
        held = objects[0]
        offset = held.pose[0, :3] - hand0
        moved = held.pose.copy()
        moved[:, :3] = path + offset
        objects[0] = ObjectParts(moved, held.points, held.part_labels, held.n_parts)
        segments.append(segment_features(path, objects, 0, steps - 1))
        ts.append(t)
        ys.append(path)
    stacked = stack_feature_demos(segments)
    w_target = fit_demonstrations(ts, ys).numpy().transpose(1, 0, 2)  # (3, N, K+1)
    relevant = relevance_labels(rules, stacked.infos[0], PART_NAMES)
    return SyntheticSkill(rules, stacked.phi, stacked.meta, w_target, relevant, stacked.names)


CALIBRATIONS = ("base_rate", "none")


def fit_meta_prior(earlier: list[SyntheticSkill], seed: int,
                   calibration: str = "base_rate") -> MetaPrior:
    """IRLS on half the earlier skills' positives and as many negatives (the paper's recipe);
    ``calibration="base_rate"`` (the default for a new skill) moves its logits from that
    balanced set's base rate to the earlier skills' relevant fraction, ``"none"`` is the
    paper's prior."""
    if calibration not in CALIBRATIONS:
        raise ValueError(f"calibration: expected one of {CALIBRATIONS}, got {calibration!r}")
    pool = meta_prior_pool([(s.meta, s.relevant) for s in earlier])
    train = select_training_set(torch.as_tensor(pool.meta_features),
                                torch.as_tensor(pool.labels), seed)
    rate = float(pool.labels.mean()) if calibration == "base_rate" else None
    return MetaPrior().fit(train.meta_features, train.labels, population_rate=rate)


def scores(selected: np.ndarray, truth: np.ndarray) -> dict:
    tp = float((selected & truth).sum())
    return {"precision": tp / max(selected.sum(), 1), "recall": tp / max(truth.sum(), 1),
            "accuracy": float((selected == truth).mean())}


def run(seed: int = 0, n_demos: int = 5, n_earlier: int = 8, kernel: str = "collapsed",
        num_samples: int = 1000, warmup: int = 200, num_chains: int = 4,
        out_dir: str | os.PathLike = "outputs/synthetic", scaling: str | None = None,
        calibration: str = "base_rate") -> dict:
    """Learn one synthetic skill with the meta and the uniform prior; returns the metrics.

    ``scaling``: :func:`skillprior.ssvs.select_features`' scaling of Φ and W̃ (None: its
    default); ``calibration``: the meta prior's (:func:`fit_meta_prior`)."""
    rng = np.random.default_rng(seed)
    earlier = [make_skill_demos(random_rules(rng), n_demos, rng) for _ in range(n_earlier)]
    skill = make_skill_demos(random_rules(rng), n_demos, rng)
    meta_prior = fit_meta_prior(earlier, seed, calibration)
    labels = np.concatenate([s.relevant.ravel() for s in earlier])
    priors = {
        "meta": meta_prior.skill_prior(torch.as_tensor(skill.meta)),  # (3, M)
        "uniform": UniformPrior.from_labels(torch.as_tensor(labels)).skill_prior(
            torch.as_tensor(skill.meta)),
    }
    phi = np.broadcast_to(skill.phi, (3, *skill.phi.shape))
    prior = torch.stack([priors["meta"], priors["uniform"]])  # (2, 3, M)
    res = select_features(np.broadcast_to(phi, (2, *phi.shape)),
                          np.broadcast_to(skill.w_target, (2, *skill.w_target.shape)), prior,
                          kernel=kernel, num_samples=num_samples, warmup=warmup,
                          num_chains=num_chains, seed=seed, progress=True,
                          **({} if scaling is None else {"scaling": scaling}))
    metrics = {"seed": seed, "n_demos": n_demos, "n_features": len(skill.names),
               "calibration": calibration}
    for i, name in enumerate(priors):
        metrics[name] = scores(res.selected[i].numpy(), skill.relevant)

    out = Path(out_dir)
    learned = Skill(list(skill.names), list(COMPONENTS), res.weights[0].permute(1, 0, 2),
                    res.intercept[0], res.selected[0],
                    metadata={"source": "synthetic", "seed": seed, "prior": "meta"})
    metrics["skill_path"] = str(learned.save(out / "skill.pt"))
    _print_table(skill, res)
    tmp = out / "metrics.json.tmp"
    tmp.write_text(json.dumps(metrics, indent=2))
    os.replace(tmp, out / "metrics.json")
    return metrics


def _print_table(skill: SyntheticSkill, res) -> None:
    names = np.array(skill.names)
    rows = [("component", "true relevant", "meta prior", "uniform prior")]
    for c, comp in enumerate(COMPONENTS):
        cols = [names[skill.relevant[c]], names[res.selected[0, c].numpy()],
                names[res.selected[1, c].numpy()]]
        rows.append((comp, *(" ".join(col) or "-" for col in cols)))
    widths = [max(len(r[i]) for r in rows) + 3 for i in range(4)]
    print(f"\nSelected features of a synthetic skill ({len(names)} features per component, "
          f"{skill.phi.shape[1]} demos):")
    for row in rows:
        print("".join(f"{cell:{w}s}" for cell, w in zip(row, widths, strict=True)).rstrip())
    print()
