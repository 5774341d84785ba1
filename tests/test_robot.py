"""Tests for skillprior.robot: cleaned URDF, arm chains, FK against references, Jacobian, IK."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import torch

from skillprior.robot import urdf
from skillprior.robot.ik import IKError, rotation_error, solve_ik, track_ik
from skillprior.robot.kinematics import TOOL_FRAMES, pr2_arm

ARMS = ("right", "left")


# --------------------------------------------------------------------------- helpers


def _front_targets(kin, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """FK (positions, wxyz) of random in-limit configurations with the tool in front of the PR2."""
    g = torch.Generator().manual_seed(seed)
    pos, quat = kin.forward(kin.sample(20 * n, g))
    front = (pos[:, 0] > 0.4) & (pos[:, 2] > 0.3) & (pos[:, 2] < 1.6)
    assert int(front.sum()) >= n
    return pos[front][:n], quat[front][:n]


def _rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _numpy_fk(urdf_path: Path, base: str, tool: str, q: dict[str, float]) -> np.ndarray:
    """Independent float64 FK: chain the URDF's joint origins and motions from base to tool."""
    joints = {j.find("child").get("link"): j for j in ET.parse(urdf_path).getroot().iter("joint")}
    chain = []
    link = tool
    while link != base:
        joint = joints[link]
        chain.append(joint)
        link = joint.find("parent").get("link")
    t = np.eye(4)
    for joint in reversed(chain):
        origin = joint.find("origin")
        attrs = {} if origin is None else origin.attrib
        xyz = [float(v) for v in attrs.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in attrs.get("rpy", "0 0 0").split()]
        step = np.eye(4)
        step[:3, :3], step[:3, 3] = _rpy_matrix(*rpy), xyz
        motion = np.eye(4)
        kind = joint.get("type")
        if kind != "fixed":
            axis_el = joint.find("axis")
            axis_text = "1 0 0" if axis_el is None else axis_el.get("xyz", "1 0 0")
            axis = np.array([float(v) for v in axis_text.split()])
            axis /= np.linalg.norm(axis)
            value = q[joint.get("name")]
            if kind == "prismatic":
                motion[:3, 3] = axis * value
            else:
                motion[:3, :3] = _axis_angle_matrix(axis, value)
        t = t @ step @ motion
    return t


def _quat_angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle (rad) between rotations given as wxyz quaternions, sign-insensitive (stable near 0)."""
    a = a / a.norm(dim=-1, keepdim=True)
    b = b / b.norm(dim=-1, keepdim=True)
    b = torch.where((a * b).sum(-1, keepdim=True) < 0, -b, b)
    return 4 * torch.atan2((a - b).norm(dim=-1), (a + b).norm(dim=-1))


# --------------------------------------------------------------------------- URDF


def test_cleaned_urdf_parses_without_transmissions_and_with_absolute_meshes():
    path = urdf.pr2_urdf_path()
    assert path.is_file() and path == urdf.pr2_urdf_path()
    root = ET.parse(path).getroot()
    assert root.tag == "robot"
    assert not root.findall(".//transmission") and not root.findall(".//gazebo")
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes
    for filename in meshes:
        assert not filename.startswith("package://") and Path(filename).is_absolute()
        assert Path(filename).is_file(), filename
    links = {link.get("name") for link in root.iter("link")}
    assert {"base_link", *TOOL_FRAMES.values()} <= links


def test_cache_location_and_atomic_rewrite(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = urdf.pr2_urdf_path()
    assert path.parent == tmp_path / "skillprior"
    mtime = path.stat().st_mtime_ns
    assert urdf.pr2_urdf_path() == path and path.stat().st_mtime_ns == mtime  # cached
    path.unlink()
    assert urdf.pr2_urdf_path().is_file()  # re-created when removed
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary left behind


def test_clean_urdf_text_strips_and_resolves(tmp_path):
    share = tmp_path / "share" / "example-robot-data"
    mesh = share / "robots" / "toy_description" / "meshes" / "a.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_text("solid a\nendsolid a\n")
    source = share / "robots" / "toy_description" / "urdf" / "toy.urdf"
    source.parent.mkdir(parents=True)
    source.write_text(
        '<robot name="toy"><link name="a"><visual><geometry>'
        '<mesh filename="package://example-robot-data/robots/toy_description/meshes/a.stl"/>'
        "</geometry></visual></link><transmission name='t'><joint name='j'/></transmission>"
        "<gazebo><plugin/></gazebo></robot>"
    )
    root = ET.fromstring(urdf.clean_urdf_text(source, share))
    assert root.find("transmission") is None and root.find("gazebo") is None
    assert root.find(".//mesh").get("filename") == mesh.as_posix()
    bad = source.with_name("bad.urdf")
    bad.write_text(
        '<robot name="b"><link name="a"><visual><geometry>'
        '<mesh filename="package://nowhere/x.stl"/></geometry></visual></link></robot>'
    )
    with pytest.raises(FileNotFoundError, match="nowhere"):
        urdf.clean_urdf_text(bad, share)


def test_missing_package_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(urdf, "_share_dir_from_metadata", lambda: None)
    monkeypatch.setattr(urdf, "_share_dir_from_sys_path", lambda: None)
    with pytest.raises(urdf.RobotDataMissingError, match="example-robot-data"):
        urdf.pr2_urdf_path()


def test_sapien_loads_the_cleaned_urdf():
    import sapien

    loader = sapien.Scene().create_urdf_loader()
    loader.fix_root_link = True
    robot = loader.load(str(urdf.pr2_urdf_path()))
    assert robot is not None
    names = {j.name for j in robot.get_active_joints()}
    for arm in ARMS:
        assert set(pr2_arm(arm).joint_names) <= names


# --------------------------------------------------------------------------- chains and FK


@pytest.mark.parametrize("arm", ARMS)
def test_chain_joints_and_limits(arm):
    kin = pr2_arm(arm)
    side = arm[0]
    assert kin.joint_names == (
        "torso_lift_joint",
        *(
            f"{side}_{j}_joint"
            for j in (
                "shoulder_pan",
                "shoulder_lift",
                "upper_arm_roll",
                "elbow_flex",
                "forearm_roll",
                "wrist_flex",
                "wrist_roll",
            )
        ),
    )
    assert kin.chain.dtype == torch.float64
    lim = kin.limits
    assert lim.continuous.tolist() == [False] * 5 + [True, False, True]
    assert torch.allclose(lim.lower[lim.continuous], torch.tensor(-math.pi, dtype=torch.float64))
    assert torch.allclose(lim.upper[lim.continuous], torch.tensor(math.pi, dtype=torch.float64))
    assert (lim.lower[~lim.continuous] < lim.upper[~lim.continuous]).all()
    assert lim.lower[0] == 0.0 and lim.upper[0] == pytest.approx(0.31)  # torso lift (m)


@pytest.mark.parametrize("arm", ARMS)
def test_fk_matches_numpy_chaining_of_the_urdf(arm):
    kin = pr2_arm(arm)
    q = kin.sample(20, torch.Generator().manual_seed(3))
    pos, quat = kin.forward(q)
    assert pos.dtype == torch.float64 and pos.shape == (20, 3) and quat.shape == (20, 4)
    assert torch.allclose(quat.norm(dim=-1), torch.ones(20, dtype=torch.float64))
    m = kin.matrix(q)
    for i in range(len(q)):
        ref = _numpy_fk(
            urdf.pr2_urdf_path(),
            "base_link",
            kin.tool_frame,
            dict(zip(kin.joint_names, q[i].tolist(), strict=True)),
        )
        assert np.abs(pos[i].numpy() - ref[:3, 3]).max() < 1e-6
        assert np.abs(m[i, :3, :3].numpy() - ref[:3, :3]).max() < 1e-6
    # leading batch dims are kept
    assert kin.forward(q.reshape(4, 5, 8))[0].shape == (4, 5, 3)


def test_fk_matches_sapien():
    import sapien

    loader = sapien.Scene().create_urdf_loader()
    loader.fix_root_link = True
    robot = loader.load(str(urdf.pr2_urdf_path()))
    active = [j.name for j in robot.get_active_joints()]
    links = {link.name: link for link in robot.get_links()}
    for arm in ARMS:
        kin = pr2_arm(arm)
        q = kin.sample(10, torch.Generator().manual_seed(4))
        pos, quat = kin.forward(q)
        for i in range(len(q)):
            full = np.zeros(robot.dof)
            for name, value in zip(kin.joint_names, q[i].tolist(), strict=True):
                full[active.index(name)] = value
            robot.set_qpos(full)
            rel = links["base_link"].entity_pose.inv() * links[kin.tool_frame].entity_pose
            # SAPIEN (PhysX) poses are float32: ~3e-7 m of round-off over the chain
            assert np.abs(rel.p - pos[i].numpy()).max() < 2e-6
            ref_q = torch.tensor(rel.q, dtype=torch.float64)
            assert _quat_angle(ref_q, quat[i]) < 1e-5


@pytest.mark.parametrize("arm", ARMS)
def test_jacobian_matches_finite_differences(arm):
    kin = pr2_arm(arm)
    q = kin.sample(5, torch.Generator().manual_seed(5))
    jac = kin.jacobian(q)
    assert jac.shape == (5, 6, 8)
    h = 1e-6
    for j in range(kin.n_joints):
        dq = torch.zeros(8, dtype=torch.float64)
        dq[j] = h
        mp, mm = kin.matrix(q + dq), kin.matrix(q - dq)
        lin = (mp[:, :3, 3] - mm[:, :3, 3]) / (2 * h)
        ang = rotation_error(mp[:, :3, :3], mm[:, :3, :3]) / (2 * h)
        assert torch.allclose(jac[:, :3, j], lin, atol=1e-6), (j, jac[:, :3, j], lin)
        assert torch.allclose(jac[:, 3:, j], ang, atol=1e-6), (j, jac[:, 3:, j], ang)


# --------------------------------------------------------------------------- IK


@pytest.mark.parametrize("arm", ARMS)
def test_ik_reaches_front_targets_within_1mm_and_respects_limits(arm):
    kin = pr2_arm(arm)
    targets, _ = _front_targets(kin, 100, seed=11)
    res = solve_ik(kin, targets, strict=True)
    assert res.q.shape == (100, 8) and res.success.all() and res.orientation_error is None
    pos, _ = kin.forward(res.q)  # independent check of the reported errors
    err = (pos - targets).norm(dim=-1)
    assert err.max() < 1e-3
    assert torch.allclose(err, res.position_error, atol=1e-12)
    assert kin.limits.contains(res.q).all()
    cont = res.q[:, kin.limits.continuous]
    assert ((cont >= -math.pi) & (cont < math.pi)).all()


@pytest.mark.parametrize("arm", ARMS)
def test_ik_with_orientation(arm):
    kin = pr2_arm(arm)
    targets, quats = _front_targets(kin, 40, seed=12)
    res = solve_ik(kin, targets, quats, orientation_tol=1e-2)
    assert res.success.all(), res.position_error[~res.success]
    pos, quat = kin.forward(res.q)
    assert (pos - targets).norm(dim=-1).max() < 1e-3
    assert _quat_angle(quat, quats).max() < 1e-2
    assert kin.limits.contains(res.q).all()


def test_unreachable_target_is_reported():
    kin = pr2_arm("right")
    reachable, _ = _front_targets(kin, 1, seed=13)
    targets = torch.cat([torch.tensor([[3.0, 0.0, 0.8]], dtype=torch.float64), reachable])
    res = solve_ik(kin, targets, restarts=2)
    assert res.success.tolist() == [False, True]
    assert res.position_error[0] > 1.0 and not res.all_success
    assert kin.limits.contains(res.q).all()  # the best attempt still respects the limits
    with pytest.raises(
        IKError, match=r"1 of 2 targets[\s\S]*target 0 at \[3\.000, 0\.000, 0\.800\]"
    ) as e:
        solve_ik(kin, targets, restarts=2, strict=True)
    assert e.value.failed.tolist() == [0]
    with pytest.raises(IKError):
        res.raise_for_failure()


def test_initial_guess_and_tracking_are_smooth():
    kin = pr2_arm("right")
    g = torch.Generator().manual_seed(14)
    q_start = kin.sample(1, g)[0]
    q_start[5] = 4.0  # continuous forearm roll past +π: wrapping to [-π, π) would jump by 2π
    p0, quat0 = kin.forward(q_start)
    # the initial guess itself is already a solution: IK keeps it
    res = solve_ik(kin, p0, quat0, q_init=q_start)
    assert res.success and int(res.attempts) == 1
    assert (res.q - q_start).abs().max() < 1e-2  # continuous joints stay within π of q_init
    wrapped = kin.wrap(q_start)
    assert -math.pi <= wrapped[5] < math.pi and wrapped[5] == pytest.approx(4.0 - 2 * math.pi)
    assert torch.equal(wrapped[~kin.limits.continuous], q_start[~kin.limits.continuous])
    # a small circle at fixed orientation, tracked from the previous solution
    t = torch.linspace(0, 2 * math.pi, 40, dtype=torch.float64)
    circle = p0 + 0.05 * torch.stack([torch.zeros_like(t), torch.sin(t), 1 - torch.cos(t)], -1)
    track = track_ik(kin, circle, quat0.expand(40, 4), q_start=q_start, strict=True)
    assert track.q.shape == (40, 8)
    steps = torch.diff(torch.cat([q_start[None], track.q]), dim=0).abs()
    assert steps.max() < 0.2, steps.max()


# --------------------------------------------------------------------------- bad input (issue 13)


def test_a_nan_waypoint_is_an_error_naming_it_not_a_nan_success():
    """On the old code the NaN waypoint failed and poisoned the next waypoint's guess: that one
    reported success with NaN (wrapped continuous) joints."""
    kin = pr2_arm("right")
    targets, quats = _front_targets(kin, 3, seed=15)
    bad = targets.clone()
    bad[1, 2] = math.nan
    with pytest.raises(ValueError, match=r"^positions: NaN or infinite values in waypoints \[1\]"):
        track_ik(kin, bad, quats, restarts=2)
    bad_quat = quats.clone()
    bad_quat[2, 0] = math.inf
    with pytest.raises(ValueError, match=r"^orientations: NaN or infinite .* waypoints \[2\]"):
        track_ik(kin, targets, bad_quat)
    q_start = kin.limits.mid.clone()
    q_start[3] = math.nan
    with pytest.raises(ValueError, match=r"^q_start: NaN"):
        track_ik(kin, targets, quats, q_start=q_start)
    with pytest.raises(ValueError, match=r"^position: NaN or infinite values in targets \[0\]"):
        solve_ik(kin, bad[1:])
    with pytest.raises(ValueError, match=r"^q_init: NaN"):
        solve_ik(kin, targets, q_init=q_start)
    # the same waypoints without the NaN are tracked, every joint finite
    good = track_ik(kin, targets, quats, restarts=2)
    assert good.success.all() and torch.isfinite(good.q).all()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda kin, p, q: solve_ik(kin, p, q_init=torch.zeros(7)), r"^q_init must be \(8,\)"),
        (lambda kin, p, q: solve_ik(kin, p, q_init=torch.zeros(2, 8)),
         r"^q_init of shape \(2, 8\) does not broadcast"),
        (lambda kin, p, q: solve_ik(kin, p, q[:1, :0]), r"^orientation must be"),
        (lambda kin, p, q: solve_ik(kin, p, torch.zeros_like(q)), r"^orientation: zero quat"),
        (lambda kin, p, q: solve_ik(kin, p[:0]), r"^position: no targets"),
        (lambda kin, p, q: solve_ik(kin, p > 0), r"^position: expected real numbers"),
        (lambda kin, p, q: solve_ik(kin, "abc"), r"^position: cannot be read"),
        (lambda kin, p, q: solve_ik(kin, p, restarts=-1), r"^restarts: expected an integer"),
        (lambda kin, p, q: solve_ik(kin, p, max_iterations=2.5), r"^max_iterations:"),
        (lambda kin, p, q: solve_ik(kin, p, position_tol=0.0), r"^position_tol:"),
        (lambda kin, p, q: solve_ik(kin, p, damping=math.nan), r"^damping:"),
        (lambda kin, p, q: solve_ik(kin, p, generator=0), r"^generator:"),
        (lambda kin, p, q: track_ik(kin, p[0]), r"^positions must be \(T, 3\)"),
        (lambda kin, p, q: track_ik(kin, p[:0]), r"^positions must be \(T, 3\) with T >= 1"),
        (lambda kin, p, q: track_ik(kin, p, q[:1]), r"^orientations must be \(3, 4\)"),
        (lambda kin, p, q: track_ik(kin, p, q_start=torch.zeros(1, 8)), r"^q_start must be"),
    ],
)
def test_bad_ik_input_names_the_argument(call, match):
    kin = pr2_arm("right")
    targets, quats = _front_targets(kin, 3, seed=16)
    with pytest.raises(ValueError, match=match):
        call(kin, targets, quats)


def test_numpy_and_integer_options_are_accepted():
    kin = pr2_arm("right")
    targets, _ = _front_targets(kin, 2, seed=17)
    ref = solve_ik(kin, targets, restarts=3)
    res = solve_ik(kin, targets.numpy(), q_init=kin.limits.mid.numpy(),
                   restarts=np.int64(3), max_iterations=np.int64(100))
    assert res.success.all() and torch.equal(res.q, ref.q)
