"""Plug-in task modules for the tests: written to a temporary directory on ``sys.path`` and
resolved as a user's would be (``module:Class``).

``TOYS``: a place task with two object sets of two slots (``PairTask``: the cup and the can, no
distractor) and one with four slots (``CrowdTask``: two distractors), both with their own
``sample_layout``.
"""

from __future__ import annotations

import itertools
import textwrap
from pathlib import Path

_COUNTER = itertools.count()

TOYS = '''
import math

import numpy as np

from skillprior.geometry import pose, rot, vec
from skillprior.sim.tasks import ObjectChoice, ObjectSet
from skillprior.sim.tasks.object_geometry import footprint_radius, place_pose
from skillprior.sim.tasks.place import HAND_START, PlaceTask
from skillprior.sim.tasks.rollouts import Layout, sample_free_spot


def _held(task, geometry, rng, hand_p):
    cup = geometry["o1"].model
    hand = pose(None, hand_p)
    cup_T = pose(rot("z", rng.uniform(-math.pi, math.pi)),
                 hand_p + vec(0.0, 0.0, -float(cup.extents[2]) * rng.uniform(0.4, 0.6)))
    return hand, np.linalg.inv(hand) @ cup_T


class PairTask(PlaceTask):
    """Two object sets of two objects: the cup (o1) onto the can (o2)."""

    name = "{pair}"
    object_sets = (
        ObjectSet(ObjectChoice("cup", "grasped", {{"handle": False}}),
                  ObjectChoice("large_can", "target")),
        ObjectSet(ObjectChoice("mug", "grasped", {{"handle": False}}),
                  ObjectChoice("tuna_can", "target")),
    )

    def sample_layout(self, geometry, rng):
        can = geometry["o2"].model
        xy = np.array([rng.uniform(0.64, 0.80), rng.uniform(-0.20, 0.10)])
        hand, grasp = _held(self, geometry, rng, self.hand_start(rng, HAND_START))
        return Layout(hand=hand, grasp=grasp,
                      poses={{"o2": place_pose(can, *xy, rng.uniform(-math.pi, math.pi),
                                              self.table_z)}},
                      capture=self.capture_pose(geometry["o1"], rng))


class CrowdTask(PlaceTask):
    """The place task with two distractors (o3, o4)."""

    name = "{crowd}"
    object_sets = tuple(
        ObjectSet(o1=s.o1, o2=s.o2, o3=s.o3, o4=ObjectChoice("banana", "distractor"))
        for s in PlaceTask.object_sets)

    def sample_layout(self, geometry, rng):
        can = geometry["o2"].model
        can_xy = np.array([rng.uniform(0.64, 0.80), rng.uniform(-0.20, 0.10)])
        hand_p = self.hand_start(rng, HAND_START)
        taken = [(can_xy, footprint_radius(can)), (hand_p[:2], 0.06)]
        poses = {{"o2": place_pose(can, *can_xy, rng.uniform(-math.pi, math.pi), self.table_z)}}
        for slot in ("o3", "o4"):
            m = geometry[slot].model
            xy = sample_free_spot(rng, (0.55, 0.95), (-0.32, 0.35), footprint_radius(m), taken,
                                  gap=0.04)
            taken.append((xy, footprint_radius(m)))
            poses[slot] = place_pose(m, *xy, rng.uniform(-math.pi, math.pi), self.table_z)
        hand, grasp = _held(self, geometry, rng, hand_p)
        return Layout(hand=hand, grasp=grasp, poses=poses,
                      capture=self.capture_pose(geometry["o1"], rng))
'''


def write_module(tmp_path: Path, monkeypatch, source: str, **fmt) -> str:
    """``source`` (``str.format``-ed with ``fmt``) as a new module in ``tmp_path``, which is put
    on ``sys.path``; returns the module's name."""
    module = f"lab_plugin_{next(_COUNTER)}"
    (tmp_path / f"{module}.py").write_text(textwrap.dedent(source).format(**fmt))
    monkeypatch.syspath_prepend(str(tmp_path))
    return module


def toy_tasks(tmp_path: Path, monkeypatch) -> tuple[str, str, str]:
    """The module of :data:`TOYS` and its two tasks' names (unique per call)."""
    k = next(_COUNTER)
    pair, crowd = f"pair{k}", f"crowd{k}"
    return write_module(tmp_path, monkeypatch, TOYS, pair=pair, crowd=crowd), pair, crowd
