"""The simulated tabletop: ground, table, a fixed-base PR2 with its head Kinect, up to 3 objects.

>>> box = trimesh.creation.box((0.20, 0.12, 0.08))
>>> scene = TableScene([SceneObject("box", box, place_on_table(box, x=0.7, y=0.0))])
>>> scene.set_joint_positions({"r_elbow_flex_joint": -1.5, "head_tilt_joint": 0.7})
>>> frame = scene.render()                     # Frame: colour, depth, cloud, segmentation
>>> cloud = scene.object_cloud("box", frame)   # (P, 3) in base_link
>>> model = scene.object_model("box")          # ObjectCloud in the box's own frame, with normals

Frames (metres, radians; poses are 4×4 float64 matrices, or xyz + wxyz quaternions on input):

- ``base`` = the PR2's ``base_link``: x forward, y left, z up. The robot's root link
  (``base_footprint``, on the floor) is placed so that ``base_link`` is SAPIEN's world origin:
  world coordinates *are* ``base`` coordinates. The floor is at ``z = -FLOOR_BELOW_BASE``
  (−0.051 m, the URDF's base_footprint → base_link offset).
- The table is a static box, long side along y, its top face at ``TableSpec.top_z`` in ``base``
  (default 0.65 m, i.e. 0.701 m above the floor), its near edge at ``TableSpec.near_x``.
- An object's frame is its mesh's coordinate frame; ``SceneObject.pose`` is ``T_base_object``.
- The head Kinect is mounted on ``head_plate_frame`` (offset ``KinectSpec.mount_xyz``); its
  pictures are returned with the optical frame in OpenCV axes (x right, y down, z forward), see
  :mod:`skillprior.sim.world.render`.

Joints are set kinematically (``set_joint_positions``: the articulation's qpos is written, link
poses follow at once); joint drives hold those positions, and gravity is off for the robot, so
``step`` (physics, for dynamic objects) leaves the robot where it was put. Objects are kinematic
by default (they stay exactly at their pose; move them with ``set_object_pose``); with
``dynamic=True`` they are rigid bodies with a convex-hull collision shape.

Rendering needs a Vulkan device: a GPU, or Mesa ≥ 24.3's lavapipe on the CPU
(``scripts/setup_system.sh`` installs it). Without one the constructor raises
:class:`~skillprior.sim.world.render.RendererUnavailableError` saying so.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from skillprior.data.frames import Frame, KinectSpec
from skillprior.geometry import quat_wxyz, xyzwxyz_to_poses
from skillprior.robot.urdf import pr2_urdf_path
from skillprior.sim.world.render import (
    ObjectCloud,
    ObjectView,
    create_render_system,
    frame_from_camera,
    fuse_object_views,
    save_scene_png,
)

MAX_OBJECTS = 8
"""The most objects a scene holds (a task's slots o1 .. oK, K <= 8)."""
FLOOR_BELOW_BASE = 0.051
"""Height of ``base_link`` above the floor (URDF joint base_footprint → base_link)."""

ROBOT_IGNORE_BIT = 1 << 30
"""Collision word-2 bit of the PR2's links: a shape with it and :data:`ROBOT_GROUP` as word 3
does not collide with them (PhysX filter); the physics run sets it on a held object."""
ROBOT_GROUP = 0x5052
"""Collision word 3 of the PR2's links: shapes sharing a word-2 bit and this word 3 do not
collide (PhysX filter)."""

DEFAULT_HEAD_TILT = 0.7
"""Head tilt (rad, positive looks down) at which the table and the arms' workspace fill the view."""

TUCKED_LEFT_ARM = {
    "l_shoulder_pan_joint": 0.06,
    "l_shoulder_lift_joint": 1.25,
    "l_upper_arm_roll_joint": 1.79,
    "l_elbow_flex_joint": -1.68,
    "l_forearm_roll_joint": -1.73,
    "l_wrist_flex_joint": -0.10,
    "l_wrist_roll_joint": -0.09,
}
"""The PR2's standard tucked pose of the left arm (out of the camera's view)."""

READY_RIGHT_ARM = {
    "r_shoulder_pan_joint": -0.67,
    "r_shoulder_lift_joint": -0.52,
    "r_upper_arm_roll_joint": -1.76,
    "r_elbow_flex_joint": -1.78,
    "r_forearm_roll_joint": -1.78,
    "r_wrist_flex_joint": -0.97,
    "r_wrist_roll_joint": 0.0,
}
"""The right arm with its gripper in front of the robot, over the table's near half.

``r_gripper_tool_frame`` is then at about (0.59, −0.20, 0.87) in ``base``, pointing forward and
down; the elbow is out to the side, and no link touches the table (default :class:`TableSpec`).
"""

DEFAULT_JOINTS = {
    "torso_lift_joint": 0.15,
    "head_pan_joint": 0.0,
    "head_tilt_joint": DEFAULT_HEAD_TILT,
    **TUCKED_LEFT_ARM,
    **READY_RIGHT_ARM,
}
"""Joint positions the scene starts in (every joint not named here starts at 0)."""


@dataclass(frozen=True)
class TableSpec:
    """The table: a box whose top face is at ``top_z`` in ``base``.

    ``depth`` is its extent along x (from ``near_x`` away from the robot), ``width`` along y
    (centred on ``centre_y``); the box reaches down to the floor.
    """

    top_z: float = 0.65
    near_x: float = 0.45
    depth: float = 0.8
    width: float = 1.2
    centre_y: float = 0.0
    rgba: tuple[float, float, float, float] = (0.62, 0.50, 0.36, 1.0)

    @property
    def height_above_floor(self) -> float:
        return self.top_z + FLOOR_BELOW_BASE

    @property
    def half_size(self) -> np.ndarray:
        return np.array([self.depth, self.width, self.height_above_floor]) / 2

    @property
    def centre(self) -> np.ndarray:
        """(3,) the box's centre in ``base``."""
        return np.array([self.near_x + self.depth / 2, self.centre_y, self.top_z]) - [
            0,
            0,
            self.height_above_floor / 2,
        ]


@dataclass(frozen=True)
class SceneObject:
    """An object to put in the scene: a name, a mesh in its own frame, and ``T_base_object``.

    ``pose`` is a (4, 4) matrix or (7,) xyz + wxyz. ``rgba`` colours the rendering.
    ``collision``: convex hulls (object frame) for physics, e.g. the catalogue's
    ``ObjectModel.collision`` (default: the mesh's convex hull). ``mass`` (kg) spreads over
    them at one density (default: ``density`` kg/m³). ``friction``: (static, dynamic) of the
    object's shapes (default: the scene's).
    """

    name: str
    mesh: trimesh.Trimesh
    pose: np.ndarray | Sequence[float]
    rgba: tuple[float, float, float, float] = (0.25, 0.40, 0.80, 1.0)
    density: float = 500.0
    collision: Sequence[trimesh.Trimesh] | None = None
    mass: float | None = None
    friction: tuple[float, float] | None = None


def pose_matrix(pose) -> np.ndarray:
    """(4, 4) float64 from a (4, 4) matrix, a (7,) xyz + wxyz vector, or a ``sapien.Pose``."""
    if hasattr(pose, "to_transformation_matrix"):
        return np.asarray(pose.to_transformation_matrix(), dtype=np.float64)
    arr = np.asarray(pose, dtype=np.float64)
    if arr.shape == (4, 4):
        return arr.copy()
    if arr.shape == (7,):
        return xyzwxyz_to_poses(arr)
    raise ValueError(f"a pose is a (4, 4) matrix or (7,) xyz + wxyz, got shape {arr.shape}")


def sapien_pose(pose):
    """A ``sapien.Pose`` (float32) from any pose :func:`pose_matrix` reads."""
    import sapien

    T = pose_matrix(pose)
    q = quat_wxyz(T[:3, :3])
    return sapien.Pose(T[:3, 3].astype(np.float32), q.astype(np.float32))


def place_on_table(
    mesh: trimesh.Trimesh, x: float, y: float, yaw: float = 0.0, table: TableSpec | None = None
) -> np.ndarray:
    """(4, 4) ``T_base_object`` that stands ``mesh`` upright on the table, rotated by ``yaw``.

    The mesh's lowest vertex touches the table top; (x, y) is where its frame's origin goes.
    """
    table = table or TableSpec()
    T = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])
    T[:3, 3] = [x, y, table.top_z - float(mesh.vertices[:, 2].min())]
    return T


@dataclass
class _Object:
    spec: SceneObject
    entity: object
    body: object


class TableScene:
    """A SAPIEN 3 scene of the PR2 at a table with up to three objects, seen by its head Kinect.

    ``objects``: up to :data:`MAX_OBJECTS` :class:`SceneObject`; ``joints``: joint positions by
    name that override :data:`DEFAULT_JOINTS`; ``dynamic``: objects are simulated rigid bodies
    rather than kinematic. Attributes: ``scene`` (``sapien.Scene``), ``robot`` (the PR2
    ``PhysxArticulation``, root fixed), ``camera`` (the mounted ``RenderCameraComponent``),
    ``joint_names`` (the robot's active joints, in qpos order), ``table``, ``kinect``.
    """

    def __init__(
        self,
        objects: Sequence[SceneObject] = (),
        *,
        table: TableSpec | None = None,
        kinect: KinectSpec | None = None,
        joints: Mapping[str, float] | None = None,
        dynamic: bool = False,
        timestep: float = 1 / 240,
        friction: tuple[float, float] = (0.6, 0.5),
    ) -> None:
        import sapien

        self.objects = tuple(objects)
        self.table = table or TableSpec()
        self.kinect = kinect or KinectSpec()
        self.dynamic = dynamic
        self.timestep = timestep
        self.friction = (float(friction[0]), float(friction[1]))

        if len(self.objects) > MAX_OBJECTS:
            raise ValueError(f"at most {MAX_OBJECTS} objects, got {len(self.objects)}")
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError(f"object names must be unique, got {names}")

        render_system = create_render_system()  # raises RendererUnavailableError with the fix
        self.scene = sapien.Scene([sapien.physx.PhysxCpuSystem(), render_system])
        self.scene.set_timestep(self.timestep)
        self.scene.set_ambient_light([0.35, 0.35, 0.35])
        self.scene.add_directional_light([0.4, 0.3, -1.0], [0.75, 0.75, 0.75])
        self.scene.add_point_light([0.3, 0.8, 2.0], [0.8, 0.8, 0.8])

        self.ground = self.scene.add_ground(
            altitude=-FLOOR_BELOW_BASE,
            render_material=sapien.render.RenderMaterial(base_color=[0.78, 0.78, 0.76, 1.0]),
        )
        self.table_entity = self._build_table()
        self.robot = self._load_robot()
        self.joint_names = [j.name for j in self.robot.get_active_joints()]
        self._links = {link.name: link for link in self.robot.get_links()}
        self.camera = self.scene.add_mounted_camera(
            "head_kinect",
            self._links["head_plate_frame"].entity,  # the link itself is refused: pass its entity
            sapien.Pose(list(self.kinect.mount_xyz)),
            self.kinect.width,
            self.kinect.height,
            self.kinect.fovy,
            self.kinect.near,
            self.kinect.far,
        )
        self._objects: dict[str, _Object] = {}
        for spec in self.objects:
            self._objects[spec.name] = self._build_object(spec)
        self.set_joint_positions({**DEFAULT_JOINTS, **dict(joints or {})})
        self.initial_joints = self.joint_positions()
        """Every active joint's position (by name) as the scene was built: where a physics run
        puts the joints it does not drive
        (:meth:`skillprior.sim.execute.physx_arm.PhysicsRunner.reset`)."""

    # -- construction ---------------------------------------------------------------------------

    def _build_table(self):
        import sapien

        builder = self.scene.create_actor_builder()
        half = self.table.half_size
        builder.add_box_collision(
            half_size=half, material=sapien.physx.PhysxMaterial(*self.friction, 0.0))
        builder.add_box_visual(
            half_size=half, material=sapien.render.RenderMaterial(base_color=list(self.table.rgba))
        )
        builder.set_initial_pose(sapien.Pose(self.table.centre.astype(np.float32)))
        return builder.build_static(name="table")

    def _load_robot(self):
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = True
        robot = loader.load(str(pr2_urdf_path()))
        robot.name = "pr2"
        # Put base_link at the world origin: world coordinates are base_link coordinates.
        links = {link.name: link for link in robot.get_links()}
        robot.set_qpos(robot.get_qpos())  # link poses are only computed once qpos is written
        T_world_root = pose_matrix(robot.get_root_pose())
        T_world_base = pose_matrix(links["base_link"].entity_pose)
        robot.set_root_pose(sapien_pose(np.linalg.inv(T_world_base) @ T_world_root))
        for link in robot.get_links():
            link.disable_gravity = True
            for shape in link.collision_shapes:
                # Ignore collisions between the PR2's own links (its collision meshes overlap in
                # the tucked pose and make the solver explode); they still collide with the rest.
                g = shape.get_collision_groups()
                shape.set_collision_groups([g[0], g[1], g[2] | ROBOT_IGNORE_BIT, ROBOT_GROUP])
        for joint in robot.get_active_joints():
            joint.set_drive_properties(stiffness=1e5, damping=1e3)
        robot.set_qpos(robot.get_qpos())
        if not np.allclose(pose_matrix(links["base_link"].entity_pose), np.eye(4), atol=1e-5):
            raise RuntimeError("could not put the PR2's base_link at the world origin")
        return robot

    def _build_object(self, spec: SceneObject) -> _Object:
        import sapien

        mesh = spec.mesh
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise TypeError(f"object {spec.name!r}: mesh must be a non-empty trimesh.Trimesh")
        # Flat shading: one vertex per face corner, with the face's normal.
        corners = np.asarray(mesh.vertices, dtype=np.float32)[mesh.faces].reshape(-1, 3)
        normals = np.repeat(np.asarray(mesh.face_normals, dtype=np.float32), 3, axis=0)
        triangles = np.arange(len(corners), dtype=np.uint32).reshape(-1, 3)
        material = sapien.render.RenderMaterial(base_color=list(spec.rgba), roughness=0.8)
        shape = sapien.render.RenderShapeTriangleMesh(
            corners, triangles, normals, np.zeros((len(corners), 2), np.float32), material
        )
        render = sapien.render.RenderBodyComponent()
        render.attach(shape)

        hulls = list(spec.collision) if spec.collision else [mesh.convex_hull]
        density = spec.density
        if spec.mass is not None:
            volume = sum(float(h.convex_hull.volume) for h in hulls)
            if not (spec.mass > 0 and volume > 0):
                raise ValueError(f"object {spec.name!r}: mass {spec.mass} over hull volume "
                                 f"{volume} m³: both must be positive")
            density = spec.mass / volume
        friction = self.friction if spec.friction is None else spec.friction
        physx_material = sapien.physx.PhysxMaterial(*(float(f) for f in friction), 0.0)
        body = sapien.physx.PhysxRigidDynamicComponent()
        for hull in hulls:
            collision = sapien.physx.PhysxCollisionShapeConvexMesh(
                np.asarray(hull.vertices, dtype=np.float32), np.ones(3, np.float32),
                physx_material
            )
            collision.set_density(density)
            body.attach(collision)
        if not self.dynamic:
            body.kinematic = True

        entity = sapien.Entity()
        entity.name = spec.name
        entity.add_component(body)
        entity.add_component(render)
        entity.set_pose(sapien_pose(spec.pose))
        self.scene.add_entity(entity)
        return _Object(spec=spec, entity=entity, body=body)

    # -- robot ----------------------------------------------------------------------------------

    def set_joint_positions(self, positions: Mapping[str, float]) -> None:
        """Set joints by name (others keep their positions); drives then hold them.

        Values are clipped to the joints' limits. Unknown names raise ``KeyError``.
        """
        qpos = np.asarray(self.robot.get_qpos(), dtype=np.float64)
        for name, value in positions.items():
            if name not in self.joint_names:
                raise KeyError(f"unknown PR2 joint {name!r}")
            qpos[self.joint_names.index(name)] = value
        limits = np.concatenate([j.limit for j in self.robot.get_active_joints()])  # (dof, 2)
        qpos = np.clip(qpos, limits[:, 0], limits[:, 1])
        self.robot.set_qpos(qpos.astype(np.float32))
        self.robot.set_qvel(np.zeros_like(qpos, dtype=np.float32))
        for joint, q in zip(self.robot.get_active_joints(), qpos, strict=True):
            joint.set_drive_target(float(q))

    def joint_positions(self) -> dict[str, float]:
        """All active joints' positions by name."""
        return dict(zip(self.joint_names, map(float, self.robot.get_qpos()), strict=True))

    def set_head(self, pan: float = 0.0, tilt: float = DEFAULT_HEAD_TILT) -> None:
        """Point the head (and the Kinect): pan about z, tilt about y (positive looks down)."""
        self.set_joint_positions({"head_pan_joint": pan, "head_tilt_joint": tilt})

    def link_pose(self, name: str) -> np.ndarray:
        """(4, 4) ``T_base_link`` of a PR2 link by name (e.g. ``r_gripper_tool_frame``)."""
        return pose_matrix(self._links[name].entity_pose)

    # -- objects --------------------------------------------------------------------------------

    @property
    def object_names(self) -> list[str]:
        return list(self._objects)

    @property
    def object_ids(self) -> dict[str, int]:
        """Object name → SAPIEN ``per_scene_id`` (the value in ``Frame.segmentation``)."""
        return {name: int(o.entity.per_scene_id) for name, o in self._objects.items()}

    @property
    def table_id(self) -> int:
        return int(self.table_entity.per_scene_id)

    @property
    def robot_ids(self) -> list[int]:
        """``per_scene_id`` of every PR2 link."""
        return [int(link.entity.per_scene_id) for link in self.robot.get_links()]

    def object_pose(self, name: str) -> np.ndarray:
        """(4, 4) ``T_base_object`` now."""
        return pose_matrix(self._objects[name].entity.pose)

    def set_object_pose(self, name: str, pose) -> None:
        """Move an object (pose: (4, 4) or (7,) xyz + wxyz, in ``base``); zeroes its velocity."""
        obj = self._objects[name]
        obj.entity.set_pose(sapien_pose(pose))
        if not obj.body.kinematic:
            obj.body.linear_velocity = np.zeros(3)
            obj.body.angular_velocity = np.zeros(3)

    def step(self, n: int = 1) -> None:
        """Advance physics ``n`` steps (moves dynamic objects; the robot is held by its drives)."""
        for _ in range(n):
            self.scene.step()

    # -- sensing --------------------------------------------------------------------------------

    def camera_pose(self) -> np.ndarray:
        """(4, 4) ``T_base_camera`` of the Kinect's optical frame (OpenCV axes) now."""
        self.scene.update_render()
        gl_to_cv = np.diag([1.0, -1.0, -1.0, 1.0])
        return np.asarray(self.camera.get_model_matrix(), dtype=np.float64) @ gl_to_cv

    def render(self, color: bool = True, points_of: Iterable[int] | None = None) -> Frame:
        """Take a head-Kinect picture of the scene as it is now (see :class:`Frame`);
        ``color=False``: without the colour picture (``Frame.color`` None; the rest the same);
        ``points_of``: ``per_scene_id`` s (e.g. ``[object_ids[name]]``, or none for a picture
        used for its depth) whose pixels alone get their points (the same values; 0 elsewhere).
        """
        self.scene.update_render()
        self.camera.take_picture()
        return frame_from_camera(self.camera, np.eye(4), self.kinect, color=color,
                                 points_of=None if points_of is None else list(points_of))

    def object_cloud(self, name: str, frame: Frame | None = None) -> np.ndarray:
        """(P, 3) the points of one object seen in ``frame`` (rendered now if ``None``), in base."""
        frame = frame if frame is not None else self.render()
        return frame.cloud(self.object_ids[name])

    def object_clouds(self, frame: Frame | None = None) -> dict[str, np.ndarray]:
        """Name → (P, 3) cloud in ``base`` for every object, from one picture."""
        frame = frame if frame is not None else self.render()
        return {name: frame.cloud(sid) for name, sid in self.object_ids.items()}

    def object_view(self, name: str, frame: Frame) -> ObjectView:
        """The object's segment of ``frame`` with its current pose (to fuse with other views)."""
        return ObjectView(
            points=frame.cloud(self.object_ids[name]),
            T_base_object=self.object_pose(name),
            camera_origin=frame.camera_origin,
        )

    def object_model(
        self,
        name: str,
        head_views: Iterable[tuple[float, float]] = ((0.0, DEFAULT_HEAD_TILT),),
        voxel: float = 0.005,
        k: int = 16,
    ) -> ObjectCloud:
        """The object's point-cloud model in its own frame, fused from head-camera views.

        ``head_views`` are (pan, tilt) head positions to render from; the head is put back where it
        was afterwards. See :func:`~skillprior.sim.world.render.fuse_object_views` for ``voxel``,
        ``k``.
        To fuse views taken with the object in different poses, collect ``object_view`` results
        and call ``fuse_object_views`` directly.
        """
        saved = self.joint_positions()
        try:
            views = []
            for pan, tilt in head_views:
                self.set_head(pan, tilt)
                views.append(self.object_view(name, self.render()))
        finally:
            self.set_joint_positions(
                {
                    "head_pan_joint": saved["head_pan_joint"],
                    "head_tilt_joint": saved["head_tilt_joint"],
                }
            )
        return fuse_object_views(views, voxel=voxel, k=k)

    def workspace_bounds(self, margin: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
        """(3,) low and high corners in ``base`` of the table top and the space above it."""
        t = self.table
        lo = np.array([t.near_x - 0.3, t.centre_y - t.width / 2, t.top_z]) - margin
        hi = np.array([t.near_x + t.depth, t.centre_y + t.width / 2, t.top_z + 0.8]) + margin
        return lo, hi

    def save_png(self, path: str | Path, frame: Frame | None = None, **kwargs) -> Path:
        """Write the colour image and the depth cloud side by side (see ``save_scene_png``).

        The cloud is cropped to :meth:`workspace_bounds` unless ``bounds`` is given.
        """
        frame = frame if frame is not None else self.render()
        kwargs.setdefault("bounds", self.workspace_bounds())
        colors = {o.name: o.rgba for o in self.objects} | {"PR2": (0.55, 0.35, 0.75)}
        kwargs.setdefault("object_colors", colors)
        return save_scene_png(path, frame, {**self.object_ids, "PR2": self.robot_ids}, **kwargs)
