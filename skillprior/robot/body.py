"""The PR2's own body: its links' visual meshes posed by forward kinematics of all its joints.

:class:`RobotBody` reads the cleaned PR2 URDF (:func:`skillprior.robot.urdf.pr2_urdf_path`):
every link's ``<visual>`` elements (STL meshes, boxes, cylinders, with their origins) and the
whole kinematic tree (pytorch-kinematics, float64). :meth:`RobotBody.triangles` gives, at a
joint configuration (name → position; joints not named are at 0, mimic joints follow their
leader), every visual triangle in ``base_link`` — what a self filter renders from the camera.

>>> body = RobotBody()
>>> tri = body.triangles({"r_elbow_flex_joint": -1.5})   # (N, 3, 3) in base_link
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence

import numpy as np
import pytorch_kinematics as pk
import torch
import trimesh

from skillprior.robot.urdf import pr2_urdf_path

__all__ = ["RobotBody"]

BASE_FRAME = "base_link"


def _origin(element: ET.Element | None) -> np.ndarray:
    """(4, 4) the URDF ``<origin xyz rpy>`` (fixed-axis roll, pitch, yaw) as a matrix."""
    T = np.eye(4)
    if element is None:
        return T
    xyz = [float(v) for v in element.get("xyz", "0 0 0").split()]
    r, p, y = (float(v) for v in element.get("rpy", "0 0 0").split())
    T[:3, :3] = trimesh.transformations.euler_matrix(r, p, y, "sxyz")[:3, :3]
    T[:3, 3] = xyz
    return T


def _geometry(geometry: ET.Element) -> trimesh.Trimesh | None:
    shape = next(iter(geometry))
    if shape.tag == "mesh":
        mesh = trimesh.load(shape.get("filename"), force="mesh")
        scale = [float(v) for v in shape.get("scale", "1 1 1").split()]
        mesh.apply_scale(scale)
        return mesh
    if shape.tag == "box":
        return trimesh.creation.box([float(v) for v in shape.get("size").split()])
    if shape.tag == "cylinder":
        return trimesh.creation.cylinder(float(shape.get("radius")), float(shape.get("length")),
                                         sections=24)
    if shape.tag == "sphere":
        return trimesh.creation.icosphere(2, float(shape.get("radius")))
    return None


class RobotBody:
    """The PR2's visual geometry and kinematic tree (see the module docstring).

    ``links``: the links with visual geometry, in URDF order; ``joint_names``: the tree's
    movable joints (pytorch-kinematics' order).
    """

    def __init__(self, urdf: str | None = None) -> None:
        path = urdf or str(pr2_urdf_path())
        text = open(path, "rb").read()
        self.chain = pk.build_chain_from_urdf(text).to(dtype=torch.float64)
        self.joint_names: list[str] = list(self.chain.get_joint_parameter_names())
        root = ET.fromstring(text)
        local: dict[str, list[np.ndarray]] = {}
        for link in root.iter("link"):
            for visual in link.findall("visual"):
                geometry = visual.find("geometry")
                mesh = None if geometry is None else _geometry(geometry)
                if mesh is None or len(mesh.faces) == 0:
                    continue
                tri = np.asarray(mesh.triangles, dtype=np.float64)  # (n, 3, 3)
                T = _origin(visual.find("origin"))
                tri = tri @ T[:3, :3].T + T[:3, 3]
                local.setdefault(link.get("name"), []).append(tri)
        self.links = list(local)
        self._local = {k: np.concatenate(v) for k, v in local.items()}

    def link_poses(self, joints: Mapping[str, float]) -> dict[str, np.ndarray]:
        """link → (4, 4) ``T_base_link`` at ``joints`` (name → position; joints not named are at
        0; names the tree does not move, such as mimic joints, are ignored)."""
        values = torch.zeros(len(self.joint_names), dtype=torch.float64)
        for name, value in joints.items():
            if name in self.joint_names:
                values[self.joint_names.index(name)] = float(value)
        fk = self.chain.forward_kinematics(values[None])
        T_root_base = fk[BASE_FRAME].get_matrix()[0].numpy()
        T_base_root = np.linalg.inv(T_root_base)
        return {k: T_base_root @ fk[k].get_matrix()[0].numpy() for k in self.links}

    def triangles(self, joints: Mapping[str, float],
                  links: Sequence[str] | None = None) -> np.ndarray:
        """(N, 3, 3) every visual triangle of ``links`` (default: all) in ``base_link`` at
        ``joints``."""
        poses = self.link_poses(joints)
        out = [self._local[k] @ poses[k][:3, :3].T + poses[k][:3, 3]
               for k in (links or self.links)]
        return np.concatenate(out) if out else np.zeros((0, 3, 3))


@functools.cache
def pr2_body() -> RobotBody:
    """The PR2's :class:`RobotBody` (built once per process)."""
    return RobotBody()
