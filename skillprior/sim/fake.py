"""Fake task files: small, fast stand-ins for the simulated demonstrations, with clear relevance.

The experiments read task files (:mod:`skillprior.data.hdf5`) written by the SAPIEN
demonstrator (:mod:`skillprior.sim.teach.generate`). To test and time them without that pipeline,
:func:`fake_task` builds a :class:`~skillprior.data.TaskData` of the same layout from
boxes: the paper's six tasks and nine skills (:data:`TASK_SKILLS`), three objects per scene
(o1 held, o2 the target, o3 a distractor; each object a part as a whole, o1 and o2 also one
affordance part each, :data:`AFFORDANCE_PARTS`: 2 + 2 + 1 parts, so M = 30 features), three
object sets of different sizes, ``n_per_set`` demos per set (paper: 5). Each skill moves the
hand from where it is to a goal that is a linear function of part features (the skill's rule,
:data:`RULES`, which is also the file's ground-truth relevance) plus a few mm of teacher's
error, along a quintic with a lift. o1 moves rigidly with the hand, the others stand still.
Nothing here is physical (no robot, no contacts); ``joint_pos`` is zero.

    python -m skillprior.apps.fake --out outputs/data/fake   # six files, ~1 s

API: ``fake_task(task, seed=0, n_per_set=5, noise=0.003) -> TaskData``;
``write_fake_tasks(directory, tasks=TASK_NAMES, seed=0, n_per_set=5) -> {task: Path}``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from skillprior.data import Demo, ObjectTrack, TaskData, write_task
from skillprior.data.affordance import affordance_labels
from skillprior.features import ObjectParts, segment_features
from skillprior.names import name_key

TASK_SKILLS: dict[str, tuple[str, ...]] = {
    "place": ("place",),
    "push": ("push_prep", "push"),
    "tilt": ("tilt",),
    "cut": ("cut_prep", "cut"),
    "pour": ("pour",),
    "wipe": ("wipe_prep", "wipe"),
}
"""The paper's six tasks and their skills, in execution order (prep skills first)."""

TASK_NAMES: tuple[str, ...] = tuple(TASK_SKILLS)

PART_NAMES = {"o1": ("handle", "tip"), "o2": ("top", "body"), "o3": ("body",)}
"""The objects' catalogue-like part labels (each a stack of boxes, :data:`STACK`)."""
AFFORDANCE_PARTS = {"o1": {"tip": ("tip",)}, "o2": {"top": ("top",)}, "o3": {}}
"""The affordance parts (stored in the file's ``affordance_parts`` attribute); the rules name
them or the whole object."""
TASK_PARTS = {o: ("whole", *parts) for o, parts in AFFORDANCE_PARTS.items()}
ROLES = {"o1": "grasped", "o2": "target", "o3": "distractor"}
JOINT_NAMES = ["torso_lift_joint", "r_shoulder_pan_joint", "r_shoulder_lift_joint",
               "r_upper_arm_roll_joint", "r_elbow_flex_joint", "r_forearm_roll_joint",
               "r_wrist_flex_joint", "r_wrist_roll_joint"]
DT = 1.0 / 32.0  # s: above the dataset's 30 Hz minimum


def _t(obj: str, part: str, kind: str, axis: str, coef: float) -> dict:
    return {"object": obj, "part": part, "kind": kind, "axis": axis, "coef": coef}


RULES: dict[str, dict[str, list[dict]]] = {
    # place o1's tip centred on o2's top
    "place": {"x": [_t("o2", "top", "pos", "x", 1.0)],
              "y": [_t("o2", "top", "pos", "y", 1.0)],
              "z": [_t("o2", "top", "pos", "z", 1.0), _t("o2", "top", "len", "z", 0.5),
                    _t("o1", "tip", "pos", "z", -1.0), _t("o1", "tip", "len", "z", 0.5)]},
    # bring the tip to the side of o2 (the whole), then push it by a random distance
    "push_prep": {"x": [_t("o2", "whole", "pos", "x", 1.0), _t("o2", "whole", "len", "x", -0.5),
                        _t("o1", "tip", "pos", "x", -1.0)],
                  "y": [_t("o2", "whole", "pos", "y", 1.0)],
                  "z": [_t("o2", "whole", "pos", "z", 1.0), _t("o1", "tip", "pos", "z", -1.0)]},
    "push": {"x": [_t("o2", "whole", "len", "x", 0.8)]},
    # tilt about o2's top edge: y depends on the top's height (a cross-axis feature)
    "tilt": {"x": [_t("o2", "top", "pos", "x", 1.0)],
             "y": [_t("o2", "top", "pos", "y", 1.0), _t("o2", "top", "pos", "z", 0.5)],
             "z": [_t("o2", "top", "pos", "z", 1.0), _t("o2", "top", "len", "z", 0.5)]},
    # the blade above o2's top, then down through the whole of it
    "cut_prep": {"x": [_t("o2", "top", "pos", "x", 1.0)],
                 "y": [_t("o2", "top", "pos", "y", 1.0)],
                 "z": [_t("o2", "top", "pos", "z", 1.0), _t("o2", "top", "len", "z", 0.5),
                       _t("o1", "tip", "pos", "z", -1.0), _t("o1", "tip", "len", "z", 0.5)]},
    "cut": {"z": [_t("o2", "whole", "len", "z", -1.0)]},
    # the tip over o2's top, offset sideways by the top's half width
    "pour": {"x": [_t("o2", "top", "pos", "x", 1.0)],
             "y": [_t("o2", "top", "pos", "y", 1.0), _t("o2", "top", "len", "y", 0.5)],
             "z": [_t("o2", "top", "pos", "z", 1.0), _t("o2", "top", "len", "z", 1.0)]},
    # the tip onto o2's top, then across its width
    "wipe_prep": {"x": [_t("o2", "top", "pos", "x", 1.0)],
                  "y": [_t("o2", "top", "pos", "y", 1.0)],
                  "z": [_t("o2", "top", "pos", "z", 1.0), _t("o2", "top", "len", "z", 0.5),
                        _t("o1", "tip", "pos", "z", -1.0)]},
    "wipe": {"y": [_t("o2", "top", "len", "y", -0.8)]},
}
"""Each skill's rule: component → terms (the dataset's relevance format)."""

LIFT = {"place": 0.06, "push_prep": 0.05, "tilt": 0.0, "cut_prep": 0.06, "pour": 0.08,
        "wipe_prep": 0.05}  # m: height of the arc over the objects (main skills move straight)


def _box_points(centre, half, rng, n):
    """``n`` points on the surface of an axis-aligned box, with outward unit normals."""
    u = rng.uniform(-1.0, 1.0, size=(n, 3))
    face = rng.integers(0, 3, size=n)
    sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    u[np.arange(n), face] = sign
    normals = np.zeros((n, 3))
    normals[np.arange(n), face] = sign
    return centre + u * half, normals


STACK = {"o1": ("tip", "handle"), "o2": ("body", "top"), "o3": ("body",)}
"""Parts from the bottom up (o1 hangs from the hand with its tip down)."""


def _object_shape(rng, obj: str, n_points: int = 60):
    """Points, normals, gt_part of a stack of box parts (object frame, bottom centre at 0)."""
    size = rng.uniform([0.04, 0.04, 0.06], [0.12, 0.12, 0.16])
    if obj == "o1":
        size[:2] *= 0.6
    pts, nrm, lab = [], [], []
    z = 0.0
    for level, part in enumerate(STACK[obj]):
        h = size[2] / len(STACK[obj])
        shrink = 1.0 - 0.25 * level
        half = np.array([size[0] / 2 * shrink, size[1] / 2 * shrink, h / 2])
        q, n = _box_points(np.array([0.0, 0.0, z + h / 2]), half, rng, n_points)
        pts.append(q)
        nrm.append(n)
        lab.append(np.full(n_points, PART_NAMES[obj].index(part)))
        z += h
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(lab)


def _quat_yaw(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _rule_value(terms, values, names) -> float:
    index = {n: i for i, n in enumerate(names)}
    total = 0.0
    for t in terms:
        k = int(t["object"][1:])
        p = TASK_PARTS[t["object"]].index(t["part"]) + 1  # feature part 1 is the whole
        total += t["coef"] * values[index[f"{t['kind']}_o{k}_p{p}_{t['axis']}"]]
    return total


def _affordance(labels: np.ndarray, obj: str) -> np.ndarray:
    return affordance_labels(AFFORDANCE_PARTS[obj], PART_NAMES[obj], labels)


def _demo(task: str, shapes, rng) -> Demo:
    """One demonstration of ``task`` with the object set ``shapes`` (o1, o2, o3)."""
    hand = [rng.normal([0.45, -0.15, 1.00], 0.04)[None]]  # (1, 3), then each skill's path
    grip = np.array([0.0, 0.0, -0.14]) + rng.normal(0.0, 0.01, 3)  # o1's frame below the hand
    table = {}
    for obj in ("o2", "o3"):
        xyz = np.array([rng.uniform(0.55, 0.85), rng.uniform(-0.35, 0.25), 0.65])
        table[obj] = np.concatenate([xyz, _quat_yaw(rng.uniform(-0.4, 0.4))])
    segments = {}
    for skill in TASK_SKILLS[task]:
        y0 = hand[-1][-1]
        steps = round(rng.uniform(1.8, 2.6) / DT) + 1
        held = np.concatenate([y0 + grip, [1.0, 0.0, 0.0, 0.0]])
        objs = [ObjectParts(held[None], shapes[0][0], _affordance(shapes[0][2], "o1"),
                            len(AFFORDANCE_PARTS["o1"]))]
        objs += [ObjectParts(table[o][None], shapes[k][0], _affordance(shapes[k][2], o),
                             len(AFFORDANCE_PARTS[o]))
                 for k, o in ((1, "o2"), (2, "o3"))]
        values, _, infos = segment_features(y0[None], objs, 0, 0)
        names = [f.name for f in infos]
        offset = np.array([_rule_value(RULES[skill].get(c, []), values, names)
                           for c in ("x", "y", "z")])
        if skill == "push":
            offset[0] += rng.uniform(0.0, 0.02)  # "the pushing distance varied randomly"
        goal = y0 + offset + rng.normal(0.0, 0.003, 3)
        s = np.linspace(0.0, 1.0, steps)
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        path = y0 + blend[:, None] * (goal - y0)
        path[:, 2] += LIFT.get(skill, 0.0) * np.sin(np.pi * blend)
        start = sum(len(h) for h in hand) - 1
        hand.append(path[1:])
        segments[skill] = (start, start + steps - 1)
    hand_pos = np.concatenate(hand)
    n_steps = hand_pos.shape[0]
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n_steps, 1))
    objects = {"o1": np.concatenate([hand_pos + grip, quat], axis=1)}
    objects.update({o: np.tile(table[o], (n_steps, 1)) for o in ("o2", "o3")})
    tracks = {
        o: ObjectTrack(name=f"box_{o}", role=ROLES[o], pose=objects[o], points=shapes[k][0],
                       normals=shapes[k][1], gt_part=shapes[k][2],
                       part_names=list(PART_NAMES[o]))
        for k, o in enumerate(("o1", "o2", "o3"))
    }
    return Demo(time=np.arange(n_steps) * DT, joint_pos=np.zeros((n_steps, 8)),
                hand_pos=hand_pos, hand_quat=quat, objects=tracks, segments=segments,
                object_set=0, arm="right", seed=0, joint_names=list(JOINT_NAMES))


def fake_task(task: str, seed: int = 0, n_per_set: int = 5, n_sets: int = 3) -> TaskData:
    """All demonstrations of one fake task (``n_sets`` object sets × ``n_per_set`` demos)."""
    if task not in TASK_SKILLS:
        raise ValueError(f"task: expected one of {TASK_NAMES}, got {task!r}")
    rng = np.random.default_rng([seed, name_key(task)])
    demos = []
    for k in range(n_sets):
        shapes = [_object_shape(rng, o) for o in ("o1", "o2", "o3")]
        for i in range(n_per_set):
            d = _demo(task, shapes, rng)
            d.object_set, d.seed = k, int(seed * 1000 + k * n_per_set + i)
            demos.append(d)
    relevance = {skill: RULES[skill] for skill in TASK_SKILLS[task]}
    return TaskData(task=task, skills=list(TASK_SKILLS[task]), demos=demos, relevance=relevance,
                    seed=int(seed), attrs={"generator": "skillprior.sim.fake",
                                           "affordance_parts": {o: {n: list(v) for n, v in
                                                                    p.items()} for o, p in
                                                                AFFORDANCE_PARTS.items()},
                                           "n_per_set": n_per_set, "n_sets": n_sets})


def write_fake_tasks(directory, tasks: Iterable[str] = TASK_NAMES, seed: int = 0,
                     n_per_set: int = 5, n_sets: int = 3) -> dict[str, Path]:
    """Write ``<directory>/<task>.h5`` for each task; returns task → path."""
    directory = Path(directory)
    return {t: write_task(directory / f"{t}.h5", fake_task(t, seed, n_per_set, n_sets))
            for t in tasks}
