"""The data contract: demonstrations, their checks and their task file, and what is read from them.

Every stage reads and writes these types; this package imports no stage (not the simulator, not
perception, not learning).

* :mod:`.demonstration` — :class:`TaskData`, :class:`Demo`, :class:`ObjectTrack`,
  :class:`KinectFrames`, :class:`PerceivedObject` and the errors;
* :mod:`.checks` — the values they must hold; :mod:`.hdf5` — the task file
  (:func:`write_task`, :func:`read_task`, :func:`validate`);
* :mod:`.arrays` — demonstrations of any robot from plain arrays (:func:`task_from_arrays`);
  :mod:`.robomimic` — import from robomimic-style HDF5 with a key mapping;
* :mod:`.skill_data` — :class:`SkillData`, one skill's arrays as learning reads them;
* :mod:`.affordance` — a file's ground-truth affordance parts; :mod:`.views` — which inputs
  perception works from (single-view or fused models, tracked or true poses).
"""

from skillprior.data.affordance import (
    affordance_definition,
    affordance_labels,
    gt_part_names,
    track_affordance_labels,
)
from skillprior.data.arrays import (
    DemoArrays,
    ObjectArrays,
    ObjectModel,
    mesh_model,
    task_from_arrays,
)
from skillprior.data.demonstration import (
    DatasetError,
    DatasetLockedError,
    Demo,
    KinectFrames,
    ObjectTrack,
    PerceivedObject,
    TaskData,
)
from skillprior.data.hdf5 import (
    FORMAT,
    FORMAT_VERSION,
    package_versions,
    read_task,
    validate,
    write_task,
)
from skillprior.data.skill_data import SkillData, names_by_component

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "DatasetError",
    "DatasetLockedError",
    "Demo",
    "DemoArrays",
    "KinectFrames",
    "ObjectArrays",
    "ObjectModel",
    "ObjectTrack",
    "PerceivedObject",
    "SkillData",
    "TaskData",
    "affordance_definition",
    "affordance_labels",
    "gt_part_names",
    "mesh_model",
    "names_by_component",
    "package_versions",
    "read_task",
    "task_from_arrays",
    "track_affordance_labels",
    "validate",
    "write_task",
]
