"""From task files to what the experiments need per skill: Φ, meta features, labels, W̃, goals.

``load_skills(files, parts="oracle") -> dict[skill, SkillData]`` reads each task file
(:func:`skillprior.data.read_task`), takes every demo's segment of every skill, and
computes, per skill over all its N demos:

* the object features Φ (M, N) and meta features (3, N, M, 8) of the segment
  (:func:`skillprior.features.segment_features`, task frame at the segment's first step);
* the ground-truth relevance (3, M) from the file's rules (:func:`relevance_labels`);
* the DMP target shape parameters W̃ (3, N, K+1) of the hand's x, y, z over the segment
  (:func:`skillprior.dmp.fit_demonstrations`, w̃_0 pinned to the goal offset), the hand's
  position at the segment's start (y0) and end (the goal), and the duration.

Parts (``parts``). Every object's first feature part is the whole object (all its points);
its labelled parts follow (:mod:`skillprior.features.object`):

* ``"oracle"``: the ground-truth affordance parts of each object
  (:meth:`skillprior.sim.tasks.task.Task.affordance_labels` of the track's catalogue labels;
  the definition comes from the file's ``affordance_parts`` attribute, else from the task
  registry for files written by :mod:`skillprior.sim.teach.generate`; files of other origin, e.g.
  :mod:`skillprior.sim.fake`, use each catalogue part as an affordance part). The
  ground-truth part names are ``("whole", *affordance names)`` per object (:func:`gt_part_names`).
* ``"extracted"``: parts found from the demonstrations by :mod:`skillprior.perception`
  (extracted per demo, matched across the task's demos, cached on disk), see
  :func:`extracted_parts`; the detected parts are the labelled parts (no separate "rest":
  the whole is always there). Labels then go through ``part_match`` (the whole ↔ "whole";
  each extracted part's best-IoU ground-truth affordance part). A part the extraction did not
  find in a demo is filled in by the part matching (the demo's most similar part or its rest:
  the whole object where it found none); :attr:`SkillData.observed` marks those features
  False in that demo (oracle parts: None, all observed), :meth:`SkillData.imputed` replaces
  them by a mean over chosen demos.

Inputs (``inputs``, :mod:`skillprior.data.views`): by default extracted parts and
their features come from what the head Kinect saw, each object's single-view model and tracked
poses (``"single_view_tracked"``); oracle parts come from ``"fused_true"``, the 4-view fused
models and the simulator's poses (the oracle perceives perfectly: a single view may never see an
affordance part, e.g. a held knife's blade or a screwdriver's tip, and a part without points has
no features). Either can be chosen explicitly. A file without head-Kinect records (e.g. a fake
one) has only the fused models and true poses: they are used with a warning.

Everything is numpy float64 except the DMP fit (torch, converted).

Loading once (:func:`loaded_once`): inside the block, :func:`read_task_file` reads each task file
once and :func:`load_skills` computes each file's skills once per (parts, inputs, DMP
constants); later calls return the same :class:`SkillData` (its arrays made read-only), so the
main job's four experiment runs on two kinds of parts read the six files once and compute the
features twice instead of four times. A file is known by its resolved path, inode, size and
modification time, so a file rewritten inside the block
(:func:`skillprior.data.write_task`
replaces it) is read again. Outside the block nothing is kept. A load that is reused does not
warn again: its warnings came from the first load.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch

from skillprior.data import TaskData, read_task
from skillprior.data.affordance import (
    affordance_definition,
    gt_part_names,
    track_affordance_labels,
)
from skillprior.data.skill_data import SkillData
from skillprior.data.views import (
    DEFAULT_INPUTS,
    ORACLE_INPUTS,
    resolve_inputs,
    with_inputs,
)
from skillprior.dmp import DMPConstants, fit_demonstrations
from skillprior.features import (
    ObjectParts,
    relevance_labels,
    segment_features,
    stack_demos,
)
from skillprior.names import WHOLE
from skillprior.perception.task_parts import task_parts

PARTS = ("oracle", "extracted")


@contextmanager
def one_torch_thread():
    """Run torch on one thread inside the block: the DMP fits, IRLS and regressions here are
    tiny, and OpenMP's thread barriers cost 100× their arithmetic (measured: an IRLS fit of the
    meta prior 1.7 ms on one thread, 225 ms on two, on a shared 2-core machine)."""
    n = torch.get_num_threads()
    if n == 1:
        yield
        return
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


def oracle_parts(data: TaskData, inputs: str = ORACLE_INPUTS
                 ) -> tuple[list[dict[str, ObjectParts]], None]:
    """Ground-truth affordance parts for every demo (no part matching needed), on the
    ``inputs``' models and poses: by default the oracle's (the fused models and true poses),
    since a single view may never see a part (a held knife's blade) and a part without points
    has no features."""
    data = with_inputs(data, resolve_inputs(data, inputs))
    definition = affordance_definition(data)
    parts = [{k: ObjectParts.ground_truth(o, track_affordance_labels(data, k, o, definition),
                                          len(definition[k]))
              for k, o in d.objects.items()} for d in data.demos]
    return parts, None


def extracted_parts(data: TaskData, inputs: str = DEFAULT_INPUTS):
    """Parts found from the demonstrations (on the ``inputs``' models and poses; choosing them
    again on a task that had them chosen changes nothing), matched across them
    (:func:`skillprior.perception.task_parts.task_parts`: cached, with the file's static
    environment, the table, as an interaction partner).

    Returns per demo {"o1": ObjectParts, ...} with the matched (consistent) part labels — the
    detected parts as the labelled parts (the whole object is always feature part 1, so an
    object without detected parts, e.g. a distractor, still has features) — and the
    ``part_match`` for :func:`relevance_labels`: per object, its feature parts' ground-truth
    parts: ``"whole"`` for the whole, then per extracted part the index into
    :func:`gt_part_names` of the affordance part it overlaps most (by IoU, majority over the
    demos), or None.
    """
    out, part_match, _ = _extracted(data, inputs)
    return out, part_match


def _extracted(data: TaskData, inputs: str = DEFAULT_INPUTS):
    """:func:`extracted_parts` and, per demo, {object key: (n_parts,) bool}: the parts the
    matching filled in because that demo's extraction did not find them
    (:attr:`skillprior.perception.part_sets.PartSet.filled`)."""
    data = with_inputs(data, resolve_inputs(data, inputs))
    matched = task_parts(data).matched
    keys = sorted(data.demos[0].objects, key=lambda k: int(k[1:]))
    definition = affordance_definition(data)
    out, votes = [], {k: None for k in keys}
    for d, parts in zip(data.demos, matched, strict=True):
        demo = {}
        for k in keys:
            track, ps = d.objects[k], parts[k]
            labels, n_parts = np.asarray(ps.labels), int(ps.n_parts)
            demo[k] = ObjectParts(track.pose, track.points, labels, n_parts)
            if votes[k] is None:
                votes[k] = [Counter() for _ in range(n_parts)]
            gt = track_affordance_labels(data, k, track, definition)
            for i in range(n_parts):
                votes[k][i][_best_gt_part(labels == i, gt, len(definition[k]))] += 1
        out.append(demo)
    part_match = [[WHOLE, *(c.most_common(1)[0][0] if c else None for c in votes[k])]
                  for k in keys]
    filled = [{k: np.asarray(parts[k].filled, bool).copy() for k in keys} for parts in matched]
    return out, part_match, filled


def _observed(infos, keys: Sequence[str], filled: Sequence[Mapping[str, np.ndarray]] | None,
              n_demos: int) -> np.ndarray | None:
    """(M, N) bool: False for the features of a part filled in by the matching in that demo
    (``filled`` per demo {object key: (n_parts,) bool}; the whole, part 1, is always observed);
    None when nothing was filled (or ``filled`` is None: oracle parts)."""
    if filled is None or not any(f.any() for demo in filled for f in demo.values()):
        return None
    obs = np.ones((len(infos), n_demos), bool)
    for j, info in enumerate(infos):
        if info.part < 2:
            continue
        key = keys[info.object - 1]
        obs[j] = [not bool(demo[key][info.part - 2]) for demo in filled]
    return obs


def _best_gt_part(mask: np.ndarray, gt_labels: np.ndarray, n_parts: int) -> int | None:
    """Index into ``("whole", *affordance parts)`` of the affordance part (labels ``gt_labels``,
    ``n_parts`` of them) with the highest IoU with ``mask``; None if it overlaps none."""
    best, best_iou = None, 0.0
    for g in range(n_parts):
        gt = gt_labels == g
        union = np.count_nonzero(mask | gt)
        iou = np.count_nonzero(mask & gt) / union if union else 0.0
        if iou > best_iou:
            best, best_iou = g + 1, iou
    return best


def task_skills(data: TaskData, parts: str = "oracle",
                constants: DMPConstants | None = None,
                inputs: str | None = None) -> dict[str, SkillData]:
    """Per skill of one task (in its execution order), its :class:`SkillData`, from the
    ``inputs``' models and poses (module docstring; None: the parts' own default, what the
    robot saw for ``extracted`` and the oracle's fused models and true poses for ``oracle``)."""
    if parts not in PARTS:
        raise ValueError(f"parts: expected one of {PARTS}, got {parts!r}")
    if inputs is None:
        inputs = ORACLE_INPUTS if parts == "oracle" else DEFAULT_INPUTS
    inputs = resolve_inputs(data, inputs)
    data = with_inputs(data, inputs)
    demo_parts, part_match, filled = ((*oracle_parts(data, inputs), None) if parts == "oracle"
                                      else _extracted(data, inputs))
    keys = sorted(data.demos[0].objects, key=lambda k: int(k[1:]))
    part_names = gt_part_names(data)
    out = {}
    for skill in data.skills:
        segs, ts, ys = [], [], []
        for d, objs in zip(data.demos, demo_parts, strict=True):
            s, e = d.segments[skill]
            if e - s + 1 < 6:
                raise ValueError(f"task {data.task!r}, skill {skill!r}: a segment of "
                                 f"{e - s + 1} steps is too short for a DMP fit")
            segs.append(segment_features(d.hand_pos, [objs[k] for k in keys], s, e))
            ts.append(d.time[s:e + 1])
            ys.append(d.hand_pos[s:e + 1])
        stacked = stack_demos(segs)
        labels = relevance_labels(data.relevance.get(skill, {}), stacked.infos[0], part_names,
                                  part_match=part_match,
                                  on_unmatched="raise" if part_match is None else "warn")
        with one_torch_thread():
            w = fit_demonstrations(ts, ys, constants).numpy().transpose(1, 0, 2)  # (3, N, K+1)
        out[skill] = SkillData(
            task=data.task, skill=skill, feature_names=stacked.names, phi=stacked.phi,
            meta=stacked.meta, labels=labels, w_target=np.ascontiguousarray(w),
            start=np.stack([y[0] for y in ys]), goal=np.stack([y[-1] for y in ys]),
            duration=np.array([t[-1] - t[0] for t in ts]), parts=parts,
            observed=_observed(stacked.infos[0], keys, filled, len(data.demos)))
    return out


@dataclass
class _Loaded:
    """What :func:`loaded_once` keeps: file key → TaskData, (file key, parts, inputs,
    constants) → the file's skills."""

    tasks: dict
    skills: dict


_LOADED: _Loaded | None = None


@contextmanager
def loaded_once() -> Iterator[None]:
    """Inside the block, task files are read and their skills computed once (module
    docstring). Nested blocks share the outermost one's store; it is dropped on exit."""
    global _LOADED
    if _LOADED is not None:
        yield
        return
    _LOADED = _Loaded({}, {})
    try:
        yield
    finally:
        _LOADED = None


def _file_key(path: Path) -> tuple:
    st = path.stat()
    return (str(path.resolve()), st.st_ino, st.st_size, st.st_mtime_ns)


def read_task_file(path: str | os.PathLike) -> TaskData:
    """:func:`skillprior.data.read_task`, read once per file inside
    :func:`loaded_once`."""
    path = Path(path)
    if _LOADED is None:
        return read_task(path)
    key = _file_key(path)
    if key not in _LOADED.tasks:
        _LOADED.tasks[key] = read_task(path)
    return _LOADED.tasks[key]


def _read_only(sd: SkillData) -> SkillData:
    """``sd`` with its arrays flagged read-only (a reused SkillData is shared by the runs)."""
    for f in fields(sd):
        v = getattr(sd, f.name)
        if isinstance(v, np.ndarray):
            v.flags.writeable = False
    return sd


def _file_skills(path: Path, name: str | None, parts: str, constants: DMPConstants | None,
                 inputs: str | None) -> dict[str, SkillData]:
    """The skills of one file (its task checked to be ``name`` unless None), computed once per
    settings inside :func:`loaded_once`."""
    key = None if _LOADED is None else (_file_key(path), parts, inputs, constants)
    if key is not None and key in _LOADED.skills:
        task, skills = _LOADED.skills[key]
    else:
        data = read_task_file(path)
        task = data.task
        if name is not None and task != name:
            raise ValueError(f"{path}: holds task {task!r}, expected {name!r}")
        skills = task_skills(data, parts, constants, inputs)
        if key is not None:
            skills = {s: _read_only(sd) for s, sd in skills.items()}
            _LOADED.skills[key] = (task, skills)
    if name is not None and task != name:
        raise ValueError(f"{path}: holds task {task!r}, expected {name!r}")
    return skills


def load_skills(files: Mapping[str, str | os.PathLike] | Iterable[str | os.PathLike],
                parts: str = "oracle", constants: DMPConstants | None = None,
                inputs: str | None = None) -> dict[str, SkillData]:
    """All skills of the given task files, task by task in the given order.

    ``files``: task → path, or paths. Raises ``ValueError`` if two tasks share a skill name or a
    file's task differs from its key; file errors come from :func:`read_task`. Inside
    :func:`loaded_once` each file's skills are computed once per settings (module docstring).
    """
    items = files.items() if isinstance(files, Mapping) else [(None, f) for f in files]
    out: dict[str, SkillData] = {}
    for name, path in items:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(
                f"task file {path} not found (write the task files with "
                "`python -m skillprior.apps.generate`, or fake ones with "
                "`python -m skillprior.apps.fake --out DIR` and set data_dir=DIR)")
        file_skills = _file_skills(path, name, parts, constants, inputs)
        for skill, sd in file_skills.items():
            if skill in out:
                raise ValueError(f"skill {skill!r} appears in two tasks ({out[skill].task!r}, "
                                 f"{sd.task!r}): skill names must be unique among the files "
                                 "loaded together (rename one, or leave its task out of "
                                 "pool_tasks)")
            out[skill] = sd
    return out


def same_task(skills: Mapping[str, SkillData], skill: str) -> list[str]:
    """The skills of ``skill``'s task (itself and its prep/main partner)."""
    return [s for s, d in skills.items() if d.task == skills[skill].task]


def other_task_skills(skills: Mapping[str, SkillData], skill: str) -> list[str]:
    """The skills of the other tasks: the meta prior's pool for ``skill`` (leave-task-out)."""
    return [s for s, d in skills.items() if d.task != skills[skill].task]


def check_targets(skills: Mapping[str, SkillData], targets: Sequence[str] | None) -> list[str]:
    """The target skills (all if None), checked to exist."""
    if targets is None:
        return list(skills)
    missing = [t for t in targets if t not in skills]
    if missing:
        raise ValueError(f"skills {missing} are not in the task files (have {list(skills)})")
    return list(targets)
