"""How much of the demonstrations' shape the object features explain.

The DMP's target shape parameters of a demo (:func:`skillprior.dmp.fit_demonstrations`, w̃_0
pinned to the goal offset) are w̃ (3, K + 1) per skill: per component, w̃_0 is the goal and
w̃_1..K the Gaussians' weights, the path's shape. Feature selection (SSVS) standardises each
column of W̃ across the N demos (:func:`skillprior.ssvs.preprocess.standardise`) and shares each
feature's γ_j across the K + 1 columns, so a column that no feature explains counts against every
feature. This module measures, per skill, component c and k = 1..K, how much of the variance of
the standardised w̃_k across demos the ground-truth part features explain:

* ``r2``: the leave-one-out R² (``1 − PRESS / Σ (y − ȳ)²``) of a ridge regression of the
  standardised w̃_k on the standardised features, with an unpenalised intercept and penalty
  λ = 1 (:data:`RIDGE`: one demo's worth of shrinkage, fixed before any result was seen). LOO
  residuals come from the hat matrix (exact for a linear smoother, ``e_i / (1 − H_ii)``).
  Pure noise scores about −(p + 1)/N, a perfect linear fit 1.
* four feature sets: ``rule`` — the features that the file's rule for component c names (its
  relevance terms, the labels feature selection is scored against); ``objects`` — every
  feature (pos and len along x, y, z of every task part) of the objects the skill's rules name;
  ``distractors`` — those of the other objects (the skill's shape should not depend on them
  beyond what the hand's start position, the origin of every pos feature, carries);
  ``all`` — every feature (p often > N: a strongly shrunk fit).
* ``beyond_goal``: what the features explain beyond the component's goal offset w̃_0
  (:func:`beyond_goal`): any path's w̃_1..K carry a part proportional to its goal offset, so
  this is the dependence of the path's *shape* on the objects.
* the control: the same statistics with the demos' feature rows shuffled (``n_shuffles``
  seeded permutations, their mean), which must score about the noise level; the difference
  ``r2 − shuffled`` is what the features explain.

Everything is read from the task file (rules from ``attrs["rules"]``, parts and poses from the
demos), so files written by older code can be compared with new ones. :func:`planned_shapes`
measures the teacher's planned paths without rendering or IK (a quick check of the via-point
rules)::

    python -m skillprior.apps.shape_check after/place.h5 --before before/place.h5 --png
    place.png
    python -m skillprior.apps.shape_check place --planned 10       # 10 planned demos per set
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from skillprior.data import Demo, TaskData
from skillprior.dmp import DMPConstants, fit_demonstrations
from skillprior.geometry import part_box, transform_points, xyzwxyz_to_poses
from skillprior.names import AXES, WHOLE
from skillprior.sim.tasks import get_task
from skillprior.sim.tasks.task import Task

RIDGE = 1.0
"""Ridge penalty on the standardised features (the intercept is not penalised)."""
FEATURE_SETS = ("rule", "objects", "distractors", "all")


# --------------------------------------------------------------------------------------------
# the statistic
# --------------------------------------------------------------------------------------------


def standardise_columns(w: np.ndarray) -> np.ndarray:
    """Columns of ``w`` (N, C) to zero mean and unit population std, as
    :func:`skillprior.ssvs.preprocess.standardise` does (a constant column: zeros)."""
    w = np.asarray(w, dtype=np.float64)
    mean, std = w.mean(axis=0), w.std(axis=0)
    const = std <= 1e-9 * (1.0 + np.abs(mean))
    return np.where(const, 0.0, (w - mean) / np.where(const, 1.0, std))


def loo_r2(x: np.ndarray, y: np.ndarray, ridge: float = RIDGE) -> np.ndarray:
    """Leave-one-out R² of a ridge regression of each column of ``y`` on ``x``.

    Args:
        x: (N, p) features (standardised here; constant ones dropped). p may be 0.
        y: (N,) or (N, C) targets.
        ridge: penalty λ ≥ 0 on the standardised features' coefficients.

    Returns:
        (C,) (or a float for 1-d ``y``): ``1 − Σ e_loo² / Σ (y − ȳ)²``; NaN where y is constant.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] != y.shape[0]:
        raise ValueError(f"x: expected shape (N, p) with N = {y.shape[0]}, got {x.shape}")
    if not ridge >= 0:
        raise ValueError(f"ridge: must be >= 0, got {ridge!r}")
    n = x.shape[0]
    if n < 3:
        raise ValueError(f"x: needs N >= 3 demos, got {n}")
    flat = y.ndim == 1
    y2 = y[:, None] if flat else y
    xs = standardise_columns(x)
    xs = xs[:, np.any(xs != 0.0, axis=0)]
    design = np.concatenate([np.ones((n, 1)), xs], axis=1)
    penalty = np.diag([0.0] + [ridge] * xs.shape[1])
    gram = design.T @ design + penalty
    hat = design @ np.linalg.pinv(gram) @ design.T
    resid = y2 - hat @ y2
    lev = np.clip(1.0 - np.diag(hat), 1e-12, None)
    press = ((resid / lev[:, None]) ** 2).sum(axis=0)
    total = ((y2 - y2.mean(axis=0)) ** 2).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        r2 = np.where(total > 1e-18, 1.0 - press / total, np.nan)
    return float(r2[0]) if flat else r2


def shuffled_r2(x: np.ndarray, y: np.ndarray, n_shuffles: int = 200, seed: int = 0,
                ridge: float = RIDGE, given: np.ndarray | None = None) -> np.ndarray:
    """The control: mean :func:`loo_r2` (or :func:`beyond_goal`, with ``given``) over
    ``n_shuffles`` seeded permutations of x's rows."""
    rng = np.random.default_rng(seed)
    if given is None:
        runs = [loo_r2(x[rng.permutation(len(x))], y, ridge) for _ in range(n_shuffles)]
    else:
        runs = [beyond_goal(x[rng.permutation(len(x))], y, given, ridge)
                for _ in range(n_shuffles)]
    return np.mean(np.asarray(runs, dtype=np.float64), axis=0)


def beyond_goal(x: np.ndarray, y: np.ndarray, goal: np.ndarray, ridge: float = RIDGE
                ) -> np.ndarray:
    """What ``x`` (N, p) explains of ``y`` (N, C) beyond the goal offset ``goal`` (N,):
    ``loo_r2([goal, x], y) − loo_r2(goal, y)``. Any path's w̃_1..K carry a part proportional
    to the goal offset (even a pure minimum-jerk path's: the forcing term has velocity and
    acceleration terms that ψ_0 does not absorb), so this is the shape's own object
    dependence: ~0 (or below, from the extra fitted coefficients) for via points that ignore
    the objects."""
    g = np.asarray(goal, dtype=np.float64).reshape(-1, 1)
    return loo_r2(np.concatenate([g, x], axis=1), y, ridge) - loo_r2(g, y, ridge)


# --------------------------------------------------------------------------------------------
# features and shape parameters from a task file
# --------------------------------------------------------------------------------------------


def part_boxes(demo: Demo, step: int, task: Task | None = None
               ) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """(slot, part) → (centre (3,), extent (3,)) in base_link at ``step``: the whole object
    (``"whole"``), each catalogue part of the file's labels and, with ``task``, the task's
    affordance parts (where its mapping fits the file's labels)."""
    out = {}
    for slot, obj in demo.objects.items():
        world = transform_points(xyzwxyz_to_poses(obj.pose[step:step + 1])[0], obj.points)
        labels = np.asarray(obj.gt_part)
        groups = {WHOLE: np.ones(len(world), bool)}
        groups |= {name: labels == i for i, name in enumerate(obj.part_names)}
        if task is not None:
            try:
                aff = task.affordance_labels(slot, obj.part_names, labels)
                names = task.task_part_names[slot][1:]
            except (ValueError, AttributeError, KeyError):
                aff, names = None, ()
            for i, name in enumerate(names):
                groups[name] = aff == i
        for name, mask in groups.items():
            if mask.any():
                out[(slot, name)] = part_box(world[mask])
    return out


def _feature_parts(demo: Demo, task: Task | None) -> dict[str, tuple[str, ...]]:
    """Slot → the parts whose features the SSVS sees: the task parts where the task's mapping
    fits the file, else the file's catalogue parts."""
    out = {}
    for slot, obj in demo.objects.items():
        try:
            task.affordance_labels(slot, obj.part_names, np.asarray(obj.gt_part))
            out[slot] = tuple(task.task_part_names[slot])
        except (ValueError, AttributeError, KeyError):
            out[slot] = tuple(obj.part_names)
    return out


def feature_value(boxes, origin: np.ndarray, key: tuple[str, str, str, str]) -> float:
    """A task-frame feature (slot, part, "pos" | "len", axis): see skillprior.sim.tasks.features."""
    slot, part, kind, axis = key
    centre, extent = boxes[(slot, part)]
    a = AXES.index(axis)
    return float(centre[a] - origin[a] if kind == "pos" else extent[a])


@dataclass(frozen=True)
class SkillShapes:
    """One skill's N demos: W̃ (3, N, K+1), its feature keys per set and their values.

    ``keys``: ``"rule:x"``, ``"rule:y"``, ``"rule:z"`` (the component's rule terms),
    ``"objects"`` (every task-part feature of the objects the skill's rules name),
    ``"distractors"`` (those of the other objects) and ``"all"``; ``values``: key → (N,).
    """

    skill: str
    w: np.ndarray
    keys: dict[str, list[tuple[str, str, str, str]]]
    values: dict[tuple[str, str, str, str], np.ndarray]

    def features(self, which: str, component: str) -> np.ndarray:
        """(N, p) the values of feature set ``which`` for ``component``."""
        keys = self.keys[f"rule:{component}"] if which == "rule" else self.keys[which]
        if not keys:
            return np.zeros((self.w.shape[1], 0))
        return np.stack([self.values[k] for k in keys], axis=1)


def _keys(rules: dict, skill: str, parts: dict[str, tuple[str, ...]],
          available) -> dict[str, list[tuple[str, str, str, str]]]:
    """The feature sets of ``skill`` (see :class:`SkillShapes`); ``available(key)`` says whether
    a feature can be computed in every demo."""
    keys: dict[str, list] = {}
    named = set()
    for a in AXES:
        terms = ((rules.get(skill) or {}).get(a) or {}).get("terms", [])
        keys[f"rule:{a}"] = [(t["object"], t["part"], t["kind"], t["axis"]) for t in terms]
        named |= {t["object"] for t in terms}
    every = [(slot, part, kind, a) for slot in sorted(parts) for part in parts[slot]
             for kind in ("pos", "len") for a in AXES]
    every = [k for k in every if available(k)]
    keys["all"] = every
    keys["objects"] = [k for k in every if k[0] in named]
    keys["distractors"] = [k for k in every if k[0] not in named]
    return keys


def skill_shapes(data: TaskData, constants: DMPConstants | None = None) -> list[SkillShapes]:
    """Per skill of a task file, its shape parameters and the part features at its start (the
    rules are the file's own, ``attrs["rules"]``; parts the file's labels, the whole objects and,
    where the current task's mapping fits the file, its affordance parts)."""
    rules = data.attrs.get("rules") or {}
    try:
        task = get_task(data.task)
    except (KeyError, ValueError):
        task = None
    seen = _feature_parts(data.demos[0], task)
    out = []
    for skill in data.skills:
        ts, ys, boxes, origins = [], [], [], []
        for d in data.demos:
            s, e = d.segments[skill]
            ts.append(d.time[s:e + 1])
            ys.append(d.hand_pos[s:e + 1])
            boxes.append(part_boxes(d, s, task))
            origins.append(d.hand_pos[s])
        with torch.no_grad():
            w = fit_demonstrations(ts, ys, constants).numpy().transpose(1, 0, 2)
        def available(key, boxes=boxes):
            return all((key[0], key[1]) in b for b in boxes)

        keys = _keys(rules, skill, seen, available)
        wanted = {k for ks in keys.values() for k in ks}
        values = {k: np.array([feature_value(b, o, k) for b, o in zip(boxes, origins,
                                                                       strict=True)])
                  for k in wanted}
        out.append(SkillShapes(skill, w, keys, values))
    return out


def planned_shapes(task: str | Task, n_per_set: int = 10, seed: int = 0,
                   config=None, constants: DMPConstants | None = None,
                   n_points: int = 4000) -> list[SkillShapes]:
    """The same as :func:`skill_shapes` for the teacher's *planned* paths, without rendering
    or IK: layouts from ``task.sample_layout``, features from points sampled on the meshes
    (with their part labels), the rule's goal with the teacher's error, ``task.waypoints`` and
    :func:`~skillprior.sim.teach.demonstrator.plan_path`, objects moved by ``task.move_objects``.
    A quick check of the via-point rules (~0.1 s per demo); seeds as the generator's."""
    from skillprior.data.affordance import LabelledCloud
    from skillprior.sim.tasks.features import PartFeatures
    from skillprior.sim.tasks.object_geometry import Geometry
    from skillprior.sim.tasks.rollouts import LayoutRejected, SkillContext
    from skillprior.sim.teach.demonstrator import DemonstratorConfig, plan_path
    from skillprior.sim.teach.generate import demo_seed

    task = get_task(task) if isinstance(task, str) else task
    cfg = config or DemonstratorConfig()
    rules = {s: task.rules[s].describe() for s in task.skills}
    got = {s: ([], [], []) for s in task.skills}  # t, y, features
    for k in range(len(task.object_sets)):
        models = {slot: c.build() for slot, c in task.object_sets[k].items()}
        geometry = {slot: Geometry(m) for slot, m in models.items()}
        cloud_rng = np.random.default_rng([seed, k])
        clouds = {}
        for slot, m in models.items():
            pts, _, lab = m.sample_points(n_points, cloud_rng)
            clouds[slot] = LabelledCloud(pts, np.asarray(lab, np.int64), m.part_names)
        for i in range(n_per_set):
            rng = np.random.default_rng(demo_seed(seed, task.name, k, i))
            for _ in range(cfg.max_attempts):
                try:
                    layout = task.sample_layout(geometry, rng)
                    break
                except LayoutRejected:
                    continue
            else:
                raise RuntimeError(f"{task.name}: no layout in {cfg.max_attempts} tries")
            hand = layout.hand
            poses = {"o1": hand @ layout.grasp, **layout.poses}
            for skill in task.skills:
                f = PartFeatures.from_clouds(clouds, poses, hand[:3, 3], task)
                ctx = SkillContext(skill, f, hand, poses, layout.grasp, geometry, task.table_z)
                goal = hand[:3, 3] + task.rules[skill].sample(f, rng)
                path, _ = plan_path(hand, task.waypoints(ctx, goal, rng), rng, cfg.rate_hz,
                                    cfg.duration_jitter, cfg.wobble_sd, cfg.pace_spread)
                moved = task.move_objects(ctx, path)
                got[skill][0].append(np.arange(len(path)) / cfg.rate_hz)
                got[skill][1].append(path[:, :3, 3])
                got[skill][2].append(f)
                hand, poses = path[-1], {slot: T[-1] for slot, T in moved.items()}
    out = []
    for skill, (ts, ys, fs) in got.items():
        with torch.no_grad():
            w = fit_demonstrations(ts, ys, constants).numpy().transpose(1, 0, 2)

        def available(key, fs=fs):
            return all(key[1] in f.boxes[key[0]] for f in fs)

        keys = _keys(rules, skill, dict(task.task_part_names), available)
        wanted = {k for ks in keys.values() for k in ks}
        values = {key: np.array([f.value(key) for f in fs]) for key in wanted}
        out.append(SkillShapes(skill, w, keys, values))
    return out


def shape_report(data: TaskData | Sequence[SkillShapes], n_shuffles: int = 200, seed: int = 0,
                 constants: DMPConstants | None = None, task: str | None = None) -> dict:
    """Per skill and component, the LOO R² of w̃_1..K (per k and their mean) on each feature set
    and its shuffled control; plus the means over the task's skills and components.

    ``data``: a task file's :class:`TaskData` or :func:`planned_shapes`' result (then name the
    ``task``). Returns ``{"task", "n_demos", "skills": {skill: {comp: {set: {"r2": [K],
    "shuffled": [K], "mean", "shuffled_mean", "beyond_goal", "beyond_goal_shuffled", "p"}}}},
    "mean": {set: {"r2", "shuffled", "beyond_goal", "beyond_goal_shuffled"}}}`` (``p``: the
    number of features; ``beyond_goal``: :func:`beyond_goal` with the component's w̃_0).
    """
    if isinstance(data, TaskData):
        shapes, task = skill_shapes(data, constants), data.task
    else:
        shapes = list(data)
    skills = {}
    pooled = {s: ([], [], [], []) for s in FEATURE_SETS}
    for sh in shapes:
        per = {}
        for c, comp in enumerate(AXES):
            y = standardise_columns(sh.w[c, :, 1:])  # (N, K)
            per[comp] = {}
            for which in FEATURE_SETS:
                x = sh.features(which, comp)
                if x.shape[1] == 0:
                    continue
                r2 = loo_r2(x, y)
                ctrl = shuffled_r2(x, y, n_shuffles, seed)
                goal = sh.w[c, :, 0]
                extra = beyond_goal(x, y, goal)
                extra_ctrl = shuffled_r2(x, y, n_shuffles, seed, given=goal)
                per[comp][which] = {"r2": r2.tolist(), "shuffled": ctrl.tolist(),
                                    "mean": float(np.nanmean(r2)),
                                    "shuffled_mean": float(np.nanmean(ctrl)),
                                    "beyond_goal": float(np.nanmean(extra)),
                                    "beyond_goal_shuffled": float(np.nanmean(extra_ctrl)),
                                    "p": int(x.shape[1])}
                pooled[which][0].append(float(np.nanmean(r2)))
                pooled[which][1].append(float(np.nanmean(ctrl)))
                pooled[which][2].append(float(np.nanmean(extra)))
                pooled[which][3].append(float(np.nanmean(extra_ctrl)))
        skills[sh.skill] = per
    mean = {s: {k: float(np.mean(v)) if v else math.nan
                for k, v in zip(("r2", "shuffled", "beyond_goal", "beyond_goal_shuffled"),
                                lists, strict=True)}
            for s, lists in pooled.items()}
    n = int(shapes[0].w.shape[1]) if shapes else 0
    return {"task": task, "n_demos": n, "skills": skills, "mean": mean}


# --------------------------------------------------------------------------------------------
# the figure and the command line
# --------------------------------------------------------------------------------------------


def plot_reports(reports: Sequence[tuple[str, dict]], path: str | Path,
                 which: str = "rule") -> Path:
    """Bars per skill component: mean LOO R² of w̃_1..K on the ``which`` features for each
    labelled report (e.g. before / after), and the shuffled control as dots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [(s, c) for s, per in reports[0][1]["skills"].items() for c in AXES
            if which in per[c]]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.1 * len(rows) + 1.5), 3.4))
    width = 0.8 / len(reports)
    colours = ["#9e9e9e", "#1f77b4", "#ff7f0e", "#2ca02c"]
    for i, (label, rep) in enumerate(reports):
        vals = [rep["skills"].get(s, {}).get(c, {}).get(which, {}) for s, c in rows]
        xs = np.arange(len(rows)) + (i - (len(reports) - 1) / 2) * width
        ax.bar(xs, [v.get("mean", np.nan) for v in vals], width, label=f"{label}",
               color=colours[i % len(colours)])
        ax.plot(xs, [v.get("shuffled_mean", np.nan) for v in vals], "k_", ms=10,
                label="shuffled features" if i == len(reports) - 1 else None)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xticks(np.arange(len(rows)), [f"{s}\n{c}" for s, c in rows], fontsize=8)
    ax.set_ylabel("LOO R² of w̃₁..K")
    ax.set_ylim(min(-0.5, ax.get_ylim()[0]), 1.0)
    n = reports[-1][1]["n_demos"]
    ax.set_title(f"{reports[-1][1]['task']}: shape explained by the {which} features "
                 f"(N = {n})", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path


HEADER = ("leave-one-out R² of the standardised shape parameters w̃_1..K on each feature set "
          "(in brackets: the same with the demos' features shuffled); beyond: what the "
          "features explain beyond the goal offset w̃_0; p: number of features; last line: "
          "the means as JSON")


def report_lines(reports: Sequence[tuple[str, dict]]) -> list[str]:
    """One console row per (label, skill, component) of ``reports`` ((label, shape_report))."""
    rows = []
    for label, rep in reports:
        for skill, per in rep["skills"].items():
            for comp, sets in per.items():
                cells = "  ".join(f"{w} {v['mean']:+.2f} ({v['shuffled_mean']:+.2f}) "
                                  f"beyond {v['beyond_goal']:+.2f} "
                                  f"({v['beyond_goal_shuffled']:+.2f}) p={v['p']}"
                                  for w, v in sets.items())
                rows.append(f"{label:6s} {skill:10s} {comp}  {cells}")
    return rows
