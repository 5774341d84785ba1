"""A user's task's mistakes surface when it is resolved (``module:Class``), each naming the task
and what is wrong; and a task's objects may be the user's meshes, whose mass and friction reach
PhysX.

Every broken task is a real module written to a temporary directory on ``sys.path``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from plugin_modules import write_module

from skillprior.sim.tasks import registry, resolve_task
from skillprior.sim.tasks.registry import TaskSpecError

HEADER = '''
from types import MappingProxyType

from skillprior.names import WHOLE
from skillprior.sim.tasks import ObjectChoice, ObjectSet
from skillprior.sim.tasks.outcomes import Band
from skillprior.sim.tasks.place import PlaceTask
from skillprior.sim.tasks.push import PushTask
from skillprior.sim.tasks.rules import Goal, SkillRule, pos
from skillprior.sim.tasks.task import Task

CUP = ObjectChoice("cup", "grasped", {{"handle": False}})
CAN = ObjectChoice("large_can", "target")
KNIFE = ObjectChoice("knife", "distractor")
'''


@pytest.fixture(autouse=True)
def _fresh_registry(monkeypatch):
    monkeypatch.setattr(registry, "_RESOLVED", {})


BROKEN = {
    "unknown part": ('''
class Broken(PlaceTask):
    name = "{name}"
    rules = {{"place": SkillRule(x=Goal(pos("o2", "lid", "x")))}}
''', r"{name}/place/x: a rule term over an unknown part: o2 has no part 'lid'"),
    "unknown slot": ('''
class Broken(PlaceTask):
    name = "{name}"
    rules = {{"place": SkillRule(x=Goal(pos("o4", WHOLE, "x")))}}
''', r"{name}/place/x: a rule term over the slot 'o4', which the task does not have "
     r"\(slots: o1, o2, o3\)"),
    "no success": ('''
class Broken(Task):
    name = "{name}"
    skills = ("place",)
    object_sets = PlaceTask.object_sets
    rules = PlaceTask.rules
    bands = PlaceTask.bands
    sample_layout = PlaceTask.sample_layout
    waypoints = PlaceTask.waypoints
''', r"{name}: method\(s\) \['success'\] not overridden \(success: the success check"),
    "no layout or waypoints": ('''
class Broken(Task):
    name = "{name}"
    skills = ("place",)
    object_sets = PlaceTask.object_sets
    rules = PlaceTask.rules
    bands = PlaceTask.bands
    success = PlaceTask.success
''', r"{name}: method\(s\) \['sample_layout', 'waypoints'\] not overridden"),
    "no held object": ('''
class Broken(PlaceTask):
    name = "{name}"
    object_sets = (ObjectSet(o2=CAN, o3=KNIFE),)
''', r"{name}: object set 0 has no held object \(o1\); its slots: o2, o3"),
    "different slots": ('''
class Broken(PlaceTask):
    name = "{name}"
    object_sets = (ObjectSet(CUP, CAN, KNIFE), ObjectSet(CUP, CAN))
''', r"{name}: object sets 0 and 1 have different slots \(o1, o2, o3 vs o1, o2\)"),
    "a gap in the slots": ('''
class Broken(PlaceTask):
    name = "{name}"
    object_sets = (ObjectSet(o1=CUP, o2=CAN, o4=KNIFE),)
''', r"{name}: object set 0 skips slot\(s\) \['o3'\]"),
    "bands missing": ('''
class Broken(PushTask):
    name = "{name}"
    bands = {{"push": PushTask.bands["push"]}}
''', r"{name}: no bands declared for skill\(s\) \['push_prep'\]"),
    "a skill without a rule": ('''
class Broken(PushTask):
    name = "{name}"
    rules = {{"push": PushTask.rules["push"]}}
''', r"{name}: skill\(s\) \['push_prep'\] have no rule"),
    "no skills": ('''
class Broken(PlaceTask):
    name = "{name}"
    skills = ()
''', r"{name}: the skill list is empty"),
    "an affordance label the object lacks": ('''
class Broken(PlaceTask):
    name = "{name}"
    affordance_parts = {{"o1": {{"bottom": ("bottom",)}}, "o2": {{"top": ("lid",)}}}}
''', r"{name}: object set 0 slot o2: catalogue object 'large_can' has no catalogue part "
     r"\(label\) \['lid'\] for the affordance part 'top'"),
    "no object sets": ('''
class Broken(PlaceTask):
    name = "{name}"
    object_sets = ()
''', r"{name}: object_sets must be a non-empty tuple of ObjectSet"),
    "a prep skill without prep_check": ('''
class Broken(PlaceTask):
    name = "{name}"
    skills = ("reach", "place")
    rules = {{"reach": PlaceTask.rules["place"], "place": PlaceTask.rules["place"]}}
    bands = {{"reach": PlaceTask.bands["place"], "place": PlaceTask.bands["place"]}}
''', r"{name}: skills \('reach',\) come before the last skill, so prep_check"),
}


@pytest.mark.parametrize("mistake", sorted(BROKEN))
def test_a_broken_task_is_refused_when_resolved(mistake, tmp_path, monkeypatch):
    source, message = BROKEN[mistake]
    name = "broken_" + mistake.replace(" ", "_")
    module = write_module(tmp_path, monkeypatch, HEADER + source, name=name)
    with pytest.raises(TaskSpecError, match=rf"^task '{name}' \({module}:Broken\): "
                                            + message.format(name=name)):
        resolve_task(f"{module}:Broken")
    assert name not in registry.resolved_tasks()  # a broken task is not known by its name


def test_a_correct_copy_of_the_broken_tasks_resolves(tmp_path, monkeypatch):
    module = write_module(tmp_path, monkeypatch, HEADER + '''
class Fine(PushTask):
    name = "fine_push"
''')
    assert resolve_task(f"{module}:Fine")().slots == ("o1", "o2", "o3")


# --------------------------------------------------------------------------------------------
# a user's mesh
# --------------------------------------------------------------------------------------------

MESH_TASK = HEADER + '''
BLOCK = ObjectChoice.from_mesh("meshes/block.stl", "meshes/block.json", "target", name="block",
                               mass=0.25, friction=(0.9, 0.8))


class BlockTask(PlaceTask):
    name = "{name}"
    object_sets = (ObjectSet(CUP, BLOCK, KNIFE),)
    affordance_parts = {{"o1": {{"bottom": ("bottom",)}}, "o2": {{"top": ("{top}",)}}}}
'''


def _block(directory) -> None:
    """A 12 × 12 × 8 cm box whose upward faces are the part ``top``, the rest ``body``."""
    (directory / "meshes").mkdir()
    box = trimesh.creation.box((0.12, 0.12, 0.08))
    box.apply_translation((0, 0, 0.04))
    box.export(directory / "meshes" / "block.stl")
    up = np.flatnonzero(box.face_normals[:, 2] > 0.9).tolist()
    rest = [i for i in range(len(box.faces)) if i not in up]
    (directory / "meshes" / "block.json").write_text(json.dumps({"top": up, "body": rest}))


def test_a_user_mesh_with_relative_paths_is_an_object_of_the_task(tmp_path, monkeypatch):
    _block(tmp_path)
    module = write_module(tmp_path, monkeypatch, MESH_TASK, name="block_place", top="top")
    task = resolve_task(f"{module}:BlockTask")()
    block = task.object_sets[0].o2
    assert block.is_mesh and block.mesh == str((tmp_path / "meshes" / "block.stl").resolve())
    model = block.build()
    assert model.part_names == ("top", "body") and model.mass == 0.25
    assert model.friction == (0.9, 0.8)
    np.testing.assert_allclose(model.extents, (0.12, 0.12, 0.08), atol=1e-9)
    assert task.object_sets[0].describe()["o2"]["friction"] == [0.9, 0.8]
    assert task.catalogue_part_names(0)["o2"] == ("top", "body")


def test_a_user_mesh_lacking_an_affordance_label_is_named(tmp_path, monkeypatch):
    _block(tmp_path)
    module = write_module(tmp_path, monkeypatch, MESH_TASK, name="block_lid", top="lid")
    with pytest.raises(TaskSpecError, match=r"object set 0 slot o2: .*block.stl \(labels "
                                            r".*block.json\) has no catalogue part \(label\) "
                                            r"\['lid'\] .* its labels: \['top', 'body'\]"):
        resolve_task(f"{module}:BlockTask")


def test_a_missing_mesh_file_is_named_when_the_module_imports(tmp_path, monkeypatch):
    module = write_module(tmp_path, monkeypatch, MESH_TASK, name="block_none", top="top")
    with pytest.raises(TaskSpecError, match=r"does not import: FileNotFoundError: object "
                                            r"'block': mesh file .*meshes/block.stl does not "
                                            r"exist"):
        resolve_task(f"{module}:BlockTask")


def test_a_user_mesh_s_friction_and_mass_reach_physx(tmp_path, monkeypatch):
    from skillprior.sim.execute.physx_world import FRICTION, PhysicalWorld

    _block(tmp_path)
    module = write_module(tmp_path, monkeypatch, MESH_TASK, name="block_physx", top="top")
    task = resolve_task(f"{module}:BlockTask")()
    models = {slot: c.build() for slot, c in task.object_sets[0].items()}
    world = PhysicalWorld(task, models, settle_s=0.5)
    objects = world.scene._objects

    def frictions(slot):
        mats = [s.physical_material for s in objects[slot].body.get_collision_shapes()]
        return {(round(m.static_friction, 6), round(m.dynamic_friction, 6)) for m in mats}

    assert frictions("o2") == {(0.9, 0.8)}
    assert frictions("o1") == frictions("o3") == {tuple(round(f, 6) for f in FRICTION)}
    assert objects["o2"].body.mass == pytest.approx(0.25, rel=1e-4)
