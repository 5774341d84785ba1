"""A learned skill as a controller's artefact: ``skill.pt2`` and what a controller needs beside.

:func:`export_skill` (or :func:`export_plan` for a :class:`~skillprior.skill.plan.SkillPlan`)
writes ONE ``torch.export`` program ``skill.pt2`` and, next to it, two files a controller runs
without skillprior:

* ``load_skill.py`` (:mod:`skillprior.skill.program_loader`; torch and the standard library):
  loads the program and checks its weights against the SHA-256 recorded in ``skill.json``;
* ``skill_features.py`` (:mod:`skillprior.skill.part_features`; numpy only): the program's
  feature input from part point clouds and the hand's position, in the skill's input order.

``program(features (B, M), y0 (B, D), duration (B,))`` returns the goal offset (B, D), the times
(B, T) and the positions (B, T, D), float64, B dynamic: the roll-out the executor commands,
over ``horizon`` × the duration with T = ``num_steps`` samples (:func:`rollout_grid` for the
plan's duration, the one grid :class:`~skillprior.sim.execute.executor.Executor` uses too). It
raises on a duration <= 0 (or NaN), and on a feature count other than M (a shape guard).

The program's extra file ``skill.json`` (``PROGRAM_INFO``, format ``PROGRAM_FORMAT``)::

    format, feature_names (M, the input order), components (D), dtype,
    duration          s, the plan's (the demos' mean); pass it as the program's duration
    rollout           {num_steps T, horizon (× duration), rate_hz, settle}: t_k = k·horizon·τ/(T−1)
    orientation       {s (n,), quat_xyzw (n, 4), ...}: the hand's rotation relative to its start
                      (base_link) at normalised time s = t / duration (clamped to [0, 1]);
                      between samples, slerp; R_hand(t) = R(s) @ R_hand(0)
    features          one entry per input, in order: name, object ("o1" ...), part
                      {index (1-based; 1 = the whole object), name}, kind ("pos" | "len"),
                      axis, frame, box
    weights_sha256    {algorithm, total, tensors {name: hex}} (program_loader.weights_digest)
    files             {loader: "load_skill.py", features: "skill_features.py"}
    inputs, outputs   shapes; metadata: the skill's
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch
from torch import Tensor, nn

from skillprior.dmp import basis_responses, rollout
from skillprior.names import WHOLE, parse_feature_name
from skillprior.skill import part_features, program_loader
from skillprior.skill.module import Skill, _is_int, _write_atomically
from skillprior.skill.plan import OrientationPath, SkillPlan

PROGRAM_FORMAT = "skillprior.skill.pt2/2"
PROGRAM_INFO = program_loader.INFO_FILE
"""Name of the extra file of a ``skill.pt2`` that describes it (JSON)."""
LOADER_FILE = "load_skill.py"
FEATURES_FILE = "skill_features.py"
SETTLE = 2.0
"""The executor's default roll-out horizon, in units of the skill's duration (the DMP runs
until it has come to rest: :class:`~skillprior.sim.execute.executor.ExecutionConfig`)."""
RATE_HZ = 30.0
"""The executor's default rate of commanded path samples (Hz)."""
FRAME = "task frame (base_link axes, origin at the hand for pos)"
BOX = "axis-aligned bounding box of the part's points"


def rollout_grid(duration: float, settle: float = SETTLE, rate_hz: float = RATE_HZ
                 ) -> tuple[int, float]:
    """``(num_steps, horizon)`` of the commanded roll-out of a skill of ``duration`` s: it spans
    ``settle`` × the duration at ``rate_hz`` (both ends included, at least 2 samples)."""
    return max(2, round(float(duration) * settle * rate_hz) + 1), float(settle)


def feature_entries(feature_names: Sequence[str],
                    part_names: Mapping[str, Sequence[str]] | None = None) -> list[dict]:
    """skill.json's ``features``: per name (``pos_o2_p1_z`` ...) what it measures.

    ``part_names``: object ("o1" ...) → the names of its parts, part 1 (the whole object)
    first (e.g. a task's ``task_part_names``); without, part 1 is ``"whole"`` and the others
    None (parts extracted from the demos have no names)."""
    out = []
    for name in feature_names:
        f = parse_feature_name(name)
        obj = f"o{f.obj}"
        names = list((part_names or {}).get(obj, (WHOLE,)))
        part = names[f.part - 1] if f.part <= len(names) else None
        out.append({"name": name, "object": obj, "part": {"index": f.part, "name": part},
                    "kind": f.kind, "axis": f.axis, "frame": FRAME, "box": BOX})
    return out


def orientation_entry(orientation: OrientationPath) -> dict:
    """skill.json's ``orientation``: the path's own key rotations (slerp between them gives
    the path exactly)."""
    s = orientation.s
    quat = orientation._slerp(s).as_quat()
    return {"s": s.tolist(), "quat_xyzw": quat.tolist(),
            "meaning": "hand rotation relative to its start, in base_link, at normalised time "
                       "s = t / duration (clamped to [0, 1]); slerp between samples; "
                       "R_hand(t) = R(s) @ R_hand(0)"}


class SkillProgram(nn.Module):
    """The module :func:`export_skill` exports: a skill's goal offset and its roll-out.

    ``forward(features (B, M), y0 (B, D), duration (B,))`` → ``(skill(features) (B, D), t (B, T),
    y (B, T, D))``, the roll-out over ``horizon`` × duration with ``num_steps`` samples.
    """

    def __init__(self, skill: Skill, num_steps: int, horizon: float):
        super().__init__()
        self.skill = skill
        self.num_steps = int(num_steps)
        self.horizon = float(horizon)
        # the DMP's responses depend only on T, the horizon and the constants: computed here,
        # once, so that the program is a few matrix products (the same numbers as rollout's)
        s, pos, vel = basis_responses(self.num_steps, self.horizon, skill.constants)
        self.register_buffer("s", s.to(skill.weights.dtype))
        self.register_buffer("pos", pos.to(skill.weights.dtype))
        self.register_buffer("vel", vel.to(skill.weights.dtype))

    def forward(self, features: Tensor, y0: Tensor, duration: Tensor
                ) -> tuple[Tensor, Tensor, Tensor]:
        torch._assert_async((duration > 0).all(), "duration: every value must be > 0 s")
        shape = self.skill.shape_parameters(features)
        dtype = self.skill.weights.dtype
        t, y, _ = rollout(shape, y0.to(dtype), duration.to(dtype), self.num_steps,
                          self.skill.constants, horizon=self.horizon,
                          responses=(self.s, self.pos, self.vel))
        return shape[..., 0], t, y


def export_skill(skill: Skill, path, duration: float, orientation: OrientationPath | None = None,
                 *, settle: float = SETTLE, rate_hz: float = RATE_HZ,
                 part_names: Mapping[str, Sequence[str]] | None = None,
                 example_batch: int = 2) -> Path:
    """Write ``skill`` as ``path`` (``skill.pt2``, atomically) with ``load_skill.py`` and
    ``skill_features.py`` beside it (see the module docstring).

    ``duration`` (s): the plan's; the roll-out grid is :func:`rollout_grid` (duration, settle,
    rate_hz). ``orientation``: the plan's path (default: constant). ``part_names``: see
    :func:`feature_entries`.
    """
    if not _is_int(example_batch) or example_batch < 2:
        raise ValueError(f"example_batch must be an integer >= 2, got {example_batch!r}")
    duration = float(duration)
    if not (duration > 0 and duration < float("inf")):
        raise ValueError(f"duration: expected a finite number of seconds > 0, got {duration}")
    orientation = OrientationPath.constant() if orientation is None else orientation
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    num_steps, horizon = rollout_grid(duration, settle, rate_hz)
    b, m, d = int(example_batch), len(skill.feature_names), len(skill.components)
    dt = skill.weights.dtype
    args = (torch.zeros(b, m, dtype=dt), torch.zeros(b, d, dtype=dt), torch.ones(b, dtype=dt))
    batch = torch.export.Dim("batch")
    program = torch.export.export(SkillProgram(skill, num_steps, horizon), args,
                                  dynamic_shapes=({0: batch}, {0: batch}, {0: batch}))
    info = {"format": PROGRAM_FORMAT, "feature_names": skill.feature_names,
            "components": skill.components, "dtype": str(dt).removeprefix("torch."),
            "duration": duration,
            "rollout": {"num_steps": num_steps, "horizon": horizon, "rate_hz": float(rate_hz),
                        "settle": float(settle),
                        "times": "t_k = k * horizon * duration / (num_steps - 1), k = 0 ... "
                                 "num_steps - 1"},
            "orientation": orientation_entry(orientation),
            "features": feature_entries(skill.feature_names, part_names),
            "weights_sha256": program_loader.weights_digest(program),
            "files": {"loader": LOADER_FILE, "features": FEATURES_FILE},
            "inputs": {"features": "(B, M) in feature_names order", "y0": "(B, D) m, the "
                       "hand's start in base_link", "duration": "(B,) s > 0 (skill.json's "
                       "duration)"},
            "outputs": {"goal_offset": "(B, D) m", "t": "(B, T) s", "y": "(B, T, D) m"},
            "metadata": skill.metadata}
    extra = {PROGRAM_INFO: json.dumps(info, default=str, allow_nan=False)}
    for module, name in ((program_loader, LOADER_FILE), (part_features, FEATURES_FILE)):
        source = inspect.getsource(module)
        _write_atomically(path.parent / name, lambda f, s=source: f.write(s.encode()))
    return _write_atomically(path, lambda f: torch.export.save(program, f, extra_files=extra))


def export_plan(plan: SkillPlan, path, **kwargs) -> Path:
    """:func:`export_skill` of the plan's skill, duration and orientation path."""
    return export_skill(plan.skill, path, plan.duration, plan.orientation, **kwargs)

