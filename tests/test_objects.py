"""Tests of the object catalogue (skillprior.sim.world.objects)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from skillprior.geometry import part_boxes
from skillprior.sim.world.object_model import ObjectModel, winding_number
from skillprior.sim.world.objects import CATALOGUE, list_objects, make_object
from skillprior.sim.world.user_meshes import load_object, save_object

NAMES = list_objects()
TOOLS = {"banana", "knife", "screwdriver", "spatula"}  # no part called "bottom"
BOXES = ["box", "cracker_box", "sugar_box", "pudding_box", "gelatin_box", "wooden_block"]
# The paper's objects (Fig. 5), under our catalogue names.
PAPER_OBJECTS = {"cup", "large_can", "screwdriver", "wooden_block", "box", "bottle", "knife",
                 "banana", "bowl", "sponge", "mustard_bottle"}
# Independent record of YCB nominal sizes (metres): (x, y, z) in our frame, None = not given.
YCB_SIZES = {
    "large_can": (0.102, 0.102, 0.139),
    "small_can": (0.066, 0.066, 0.101),
    "mustard_bottle": (0.095, 0.058, 0.190),
    "wooden_block": (0.200, 0.085, 0.085),
    "cracker_box": (0.158, 0.060, 0.210),
    "sugar_box": (0.089, 0.038, 0.175),
    "bowl": (0.159, 0.159, 0.053),
    "sponge": (0.114, 0.072, 0.014),
    "banana": (0.190, None, 0.036),
    "knife": (0.215, None, None),
    "screwdriver": (0.215, 0.031, 0.031),
    "spatula": (0.350, 0.083, 0.035),
    "plate": (0.258, 0.258, 0.024),
}


@pytest.fixture(scope="module")
def models() -> dict[str, ObjectModel]:
    return {name: make_object(name) for name in NAMES}


def _pts(model: ObjectModel, part: str, n: int = 3000, seed: int = 0):
    p, nrm, lab = model.sample_points(n, np.random.default_rng(seed))
    sel = lab == model.part_id(part)
    assert sel.any(), f"{model.name}: no samples on {part}"
    return p[sel], nrm[sel]


# -- the catalogue --------------------------------------------------------------------------


def test_catalogue_covers_the_paper_and_three_sets_per_task():
    assert PAPER_OBJECTS <= set(NAMES)
    assert len(NAMES) >= 18
    assert NAMES == sorted(CATALOGUE)


@pytest.mark.parametrize("name", NAMES)
def test_object_builds_closed_and_labelled(models, name):
    m = models[name]
    assert m.name == name
    assert m.n_parts >= 2
    assert m.face_part.shape == (len(m.mesh.faces),)
    assert m.face_part.dtype == np.int64
    assert set(np.unique(m.face_part)) == set(range(m.n_parts)), "every part has faces"
    assert np.all(m.part_areas() > 0)
    assert m.mesh.vertices.dtype == np.float64
    assert m.mesh.is_watertight and m.mesh.is_winding_consistent
    assert m.mesh.is_volume and m.volume > 0
    assert m.mesh.area_faces.min() > 0, "no degenerate faces"
    assert m.mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-12), "rests on z = 0"
    assert m.mass == pytest.approx(CATALOGUE[name].mass)
    assert m.density > 0


@pytest.mark.parametrize("name", NAMES)
def test_sizes_match_the_documented_table(models, name):
    ext = models[name].extents
    for got, want in zip(ext, CATALOGUE[name].nominal_extents, strict=True):
        if want is not None:
            assert got == pytest.approx(want, abs=max(0.002, 0.03 * want))


@pytest.mark.parametrize("name", sorted(YCB_SIZES))
def test_sizes_match_ycb(models, name):
    for got, want in zip(models[name].extents, YCB_SIZES[name], strict=True):
        if want is not None:
            assert got == pytest.approx(want, abs=max(0.003, 0.05 * want))


@pytest.mark.parametrize("name", NAMES)
def test_frame_convention(models, name):
    m = models[name]
    lo, hi = m.bounds
    # symmetric about the x-z plane (the banana's footprint is centred instead)
    assert lo[1] == pytest.approx(-hi[1], abs=1e-9)
    if name in ("cup", "mug"):
        assert hi[0] > -lo[0] + 0.015, "handle towards +x"
    else:
        assert lo[0] == pytest.approx(-hi[0], abs=1e-9)
    if m.extents[0] > 2.0 * m.extents[1] and m.extents[0] > 2.0 * m.extents[2]:
        assert name in {"banana", "knife", "screwdriver", "spatula", "wooden_block"}


# -- sampling -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_sampled_normals_are_unit_and_outward(models, name):
    m = models[name]
    p, n, part = m.sample_points(300, np.random.default_rng(1))
    assert p.shape == n.shape == (300, 3) and part.shape == (300,)
    assert p.dtype == n.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    eps = 2e-5
    assert np.all(winding_number(m.mesh, p + eps * n) < 0.5), "p + eps n must be outside"
    assert np.all(winding_number(m.mesh, p - eps * n) > 0.5), "p - eps n must be inside"
    # the points are on the surface: within the bounding box
    assert np.all(p >= m.bounds[0] - 1e-12) and np.all(p <= m.bounds[1] + 1e-12)


def test_winding_number_detects_outside_points(models):
    m = models["large_can"]
    assert m.contains(np.array([[0.0, 0.0, 0.07]]))[0]
    assert not m.contains(np.array([[0.0, 0.0, 0.2]]))[0]
    assert not m.contains(np.array([[0.06, 0.0, 0.07]]))[0]
    # the cup's cavity is outside its (thin-walled) mesh
    assert not models["cup"].contains(np.array([[0.0, 0.0, 0.03]]))[0]


def test_sampling_is_reproducible_and_area_weighted(models):
    m = models["cup"]
    a = m.sample_points(2000, np.random.default_rng(7))
    b = m.sample_points(2000, np.random.default_rng(7))
    c = m.sample_points(2000, np.random.default_rng(8))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])
    _, _, part = m.sample_points(20000, np.random.default_rng(0))
    frac = np.bincount(part, minlength=m.n_parts) / len(part)
    np.testing.assert_allclose(frac, m.part_areas() / m.part_areas().sum(), atol=0.015)


def test_sample_points_rejects_a_non_generator(models):
    with pytest.raises(TypeError, match="Generator"):
        models["cup"].sample_points(10, 0)


# -- parts where they belong ----------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(set(NAMES) - TOOLS))
def test_bottom_is_on_the_table_facing_down(models, name):
    p, n = _pts(models[name], "bottom")
    assert np.all(p[:, 2] < 1e-9)
    np.testing.assert_allclose(n, np.tile([0.0, 0.0, -1.0], (len(n), 1)), atol=1e-9)


@pytest.mark.parametrize(("name", "rim"), [("cup", "opening"), ("mug", "opening"),
                                           ("bowl", "rim")])
def test_container_opening_is_the_rim_at_the_top(models, name, rim):
    m = models[name]
    top = m.bounds[1, 2]
    p, n = _pts(m, rim)
    assert np.all(p[:, 2] > top - 1e-9)
    assert np.all(n[:, 2] > 0.99)
    r = np.hypot(p[:, 0], p[:, 1])
    assert r.min() > 0.8 * (m.extents[1] / 2.0), "an annulus at the rim, not a lid"
    pi, ni = _pts(m, "inside")
    assert np.all(np.hypot(pi[:, 0], pi[:, 1]) < m.extents[1] / 2.0)
    assert ni[:, 2].mean() > 0.2, "inside faces the cavity: up and inwards"


@pytest.mark.parametrize("size", [{}, {"diameter": 0.18, "height": 0.065, "foot_diameter": 0.08},
                                  {"diameter": 0.14, "height": 0.045, "foot_diameter": 0.065,
                                   "lip": 0.02}])
def test_bowl_lips_are_the_top_of_each_wall(size):
    """The outer lip is the outer wall's top ``lip`` (z from the rim down), the inner lip the
    inner wall's matching band: rim + lips is an opening region with a real thickness."""
    m = make_object("bowl", **size)
    lip, top = size.get("lip", 0.015), m.bounds[1, 2]
    r_top = m.extents[0] / 2.0
    outer, n_out = _pts(m, "outer_lip")
    inner, n_in = _pts(m, "inner_lip")
    faces, verts = np.asarray(m.mesh.faces), np.asarray(m.mesh.vertices)
    vo = verts[np.unique(faces[m.face_part == m.part_id("outer_lip")])]
    vi = verts[np.unique(faces[m.face_part == m.part_id("inner_lip")])]
    assert vo[:, 2].min() == pytest.approx(top - lip, abs=1e-9)
    assert vo[:, 2].max() == pytest.approx(top, abs=1e-9)
    assert vi[:, 2].max() == pytest.approx(top, abs=1e-9)
    assert abs(vi[:, 2].min() - (top - lip)) < 0.002  # offset of the outer band by the wall
    assert np.all((n_out[:, :2] * outer[:, :2]).sum(axis=1) > 0), "outer lip faces outwards"
    assert np.all((n_in[:, :2] * inner[:, :2]).sum(axis=1) < 0), "inner lip faces the cavity"
    assert np.hypot(outer[:, 0], outer[:, 1]).min() > 0.9 * r_top
    for rest, lips in (("outside", outer), ("inside", inner)):
        q, _ = _pts(m, rest)
        assert q[:, 2].max() <= lips[:, 2].min() + 1e-9, rest
    with pytest.raises(ValueError, match="lip"):
        make_object("bowl", lip=0.06)


def test_banana_middle_is_the_central_quarter(models):
    m = models["banana"]
    mid, _ = _pts(m, "middle")
    body, _ = _pts(m, "body")
    length = m.extents[0]
    assert abs(mid[:, 0].mean()) < 0.01 * length, "centred on the arc"
    assert 0.2 * length < np.ptp(mid[:, 0]) < 0.35 * length
    assert np.ptp(mid[:, 2]) == pytest.approx(m.extents[2], abs=1e-3), "the full thickness"
    assert np.all(np.abs(body[:, 0]) > 0.1 * length), "the body is the rest, both sides"
    assert (body[:, 0] < 0).any() and (body[:, 0] > 0).any()


def test_cup_and_mug_handles_stick_out_at_plus_x(models):
    for name in ("cup", "mug"):
        m = models[name]
        p, _ = _pts(m, "handle")
        body, _ = _pts(m, "body")
        assert p[:, 0].min() > 0.0
        assert p[:, 0].max() > body[:, 0].max() + 0.015
        assert np.abs(p[:, 1]).max() < 0.01
        assert 0.1 * m.extents[2] < p[:, 2].min() and p[:, 2].max() < 0.95 * m.extents[2]


def test_plate_top_faces_up_and_rim_at_the_edge(models):
    m = models["plate"]
    _, n = _pts(m, "top")
    assert n[:, 2].mean() > 0.7
    rim, _ = _pts(m, "rim")
    assert np.hypot(rim[:, 0], rim[:, 1]).min() > 0.9 * m.extents[0] / 2.0


@pytest.mark.parametrize("name", ["large_can", "small_can", "tuna_can", "wooden_block", "sponge",
                                  "cutting_board", *BOXES])
def test_top_is_the_upper_face(models, name):
    m = models[name]
    p, n = _pts(m, "top")
    np.testing.assert_allclose(p[:, 2], m.bounds[1, 2], atol=1e-9)
    np.testing.assert_allclose(n[:, 2], 1.0, atol=1e-9)


@pytest.mark.parametrize("name", BOXES)
def test_box_faces(models, name):
    m = models[name]
    lo, hi = m.bounds
    for part, axis, sign in [("side_xpos", 0, 1), ("side_xneg", 0, -1), ("side_ypos", 1, 1),
                             ("side_yneg", 1, -1)]:
        p, n = _pts(m, part)
        np.testing.assert_allclose(p[:, axis], hi[axis] if sign > 0 else lo[axis], atol=1e-9)
        np.testing.assert_allclose(n[:, axis], sign, atol=1e-9)


def test_knife_blade_at_plus_x_edge_down(models):
    m = models["knife"]
    blade, _ = _pts(m, "blade")
    handle, _ = _pts(m, "handle")
    assert blade[:, 0].min() > handle[:, 0].max() - 1e-9
    assert blade[:, 0].max() == pytest.approx(m.bounds[1, 0], abs=2e-3)
    assert blade[:, 2].min() == pytest.approx(0.0, abs=1e-4), "cutting edge on z = 0"
    assert np.ptp(blade[:, 1]) < 0.003, "a thin blade"


def test_screwdriver_tip_shaft_handle_order(models):
    m = models["screwdriver"]
    tip, _ = _pts(m, "tip", n=20000)
    shaft, _ = _pts(m, "shaft")
    handle, _ = _pts(m, "handle")
    assert tip[:, 0].min() >= shaft[:, 0].max() - 1e-9
    assert shaft[:, 0].min() >= handle[:, 0].max() - 1e-9
    assert tip[:, 0].max() == pytest.approx(m.bounds[1, 0], abs=1e-3)
    assert np.ptp(shaft[:, 1]) < np.ptp(handle[:, 1]) / 3.0


def test_spatula_blade_flat_at_plus_x(models):
    m = models["spatula"]
    blade, _ = _pts(m, "blade")
    handle, _ = _pts(m, "handle")
    assert blade[:, 0].min() > handle[:, 0].max() - 1e-9
    assert blade[:, 2].max() < 0.004
    grip = handle[handle[:, 0] < 0.0]  # the handle proper, without the widening neck
    assert np.ptp(blade[:, 1]) > 2.5 * np.ptp(grip[:, 1])
    assert grip[:, 2].max() > 0.5 * m.extents[2], "the handle rises towards -x"


def test_banana_ends(models):
    m = models["banana"]
    stem, _ = _pts(m, "stem")
    tip, _ = _pts(m, "tip")
    body, _ = _pts(m, "body")
    assert stem[:, 0].max() < body[:, 0].mean() < tip[:, 0].min()


def test_bottle_opening_on_top_of_the_neck(models):
    m = models["bottle"]
    opening, n = _pts(m, "opening")
    neck, _ = _pts(m, "neck")
    body, _ = _pts(m, "body")
    np.testing.assert_allclose(opening[:, 2], m.bounds[1, 2], atol=1e-9)
    assert np.all(n[:, 2] > 0.99)
    assert body[:, 2].max() <= neck[:, 2].min() + 1e-9
    assert np.hypot(neck[:, 0], neck[:, 1]).max() < 0.5 * m.extents[0] / 2.0 + 0.002


def test_mustard_cap_on_top(models):
    m = models["mustard_bottle"]
    cap, _ = _pts(m, "cap")
    body, _ = _pts(m, "body")
    assert cap[:, 2].min() >= body[:, 2].max() - 1e-9


def test_part_boxes(models):
    m = models["cracker_box"]
    p, _, part = m.sample_points(5000, np.random.default_rng(0))
    centres, extents = part_boxes(p, part, n_parts=m.n_parts + 1)
    assert centres.shape == extents.shape == (m.n_parts + 1, 3)
    b = m.part_id("bottom")
    np.testing.assert_allclose(centres[b], [0.0, 0.0, 0.0], atol=5e-3)
    np.testing.assert_allclose(extents[b], [0.158, 0.060, 0.0], atol=5e-3)
    assert np.all(np.isnan(centres[-1])) and np.all(np.isnan(extents[-1]))
    with pytest.raises(ValueError, match="part labels"):
        part_boxes(p, part[:-1])


# -- collision ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_collision_hulls_are_convex_and_cover_the_surface(models, name):
    m = models[name]
    assert m.collision and all(h.is_convex and h.volume > 0 for h in m.collision)
    total = sum(h.volume for h in m.collision)
    assert m.volume * 0.999 <= total <= 1.3 * m.volume
    p, _, _ = m.sample_points(300, np.random.default_rng(2))
    # signed distance to each hull's planes: <= 0 inside
    dist = np.full(len(p), np.inf)
    for h in m.collision:
        d = np.einsum("fi,pfi->pf", h.face_normals, p[:, None, :] - h.triangles[None, :, 0])
        dist = np.minimum(dist, d.max(axis=1))
    assert np.all(dist < 1e-6)


# -- overrides ------------------------------------------------------------------------------


def test_size_overrides_and_mass_scaling():
    can = make_object("large_can", diameter=0.2, height=0.1)
    np.testing.assert_allclose(can.extents, [0.2, 0.2, 0.1], atol=1e-9)
    ref = make_object("large_can")
    assert can.mass == pytest.approx(ref.mass * can.volume / ref.volume)
    assert make_object("large_can", mass=1.5).mass == 1.5
    box = make_object("box", length=0.3, width=0.1, height=0.05)
    np.testing.assert_allclose(box.extents, [0.3, 0.1, 0.05], atol=1e-12)
    plain = make_object("cup", handle=False)
    assert "handle" not in plain.part_names and plain.mesh.is_watertight
    with pytest.raises(TypeError, match="accepted"):
        make_object("large_can", radius=0.1)
    with pytest.raises(KeyError, match="unknown object"):
        make_object("teapot")


def test_object_model_validates_labels(models):
    m = models["sponge"]
    with pytest.raises(ValueError, match="part labels for a mesh"):
        ObjectModel("x", m.mesh, m.part_names, m.face_part[:-1], 1.0)
    with pytest.raises(ValueError, match="parts without faces"):
        ObjectModel("x", m.mesh, (*m.part_names, "extra"), m.face_part, 1.0)
    with pytest.raises(KeyError, match="no part"):
        m.part_id("handle")


# -- user meshes ----------------------------------------------------------------------------


@pytest.mark.parametrize(("mesh_ext", "label_ext"), [(".ply", ".json"), (".stl", ".npy"),
                                                     (".obj", ".json")])
def test_load_object_round_trip(models, tmp_path, mesh_ext, label_ext):
    m = models["cup"]
    mesh_path, label_path = tmp_path / f"cup{mesh_ext}", tmp_path / f"cup{label_ext}"
    save_object(m, mesh_path, label_path)
    names = m.part_names if label_ext == ".npy" else None
    got = load_object(mesh_path, label_path, part_names=names, mass=0.03)
    assert got.name == "cup" and got.part_names == m.part_names
    assert len(got.mesh.faces) == len(m.mesh.faces)
    np.testing.assert_array_equal(got.face_part, m.face_part)
    np.testing.assert_allclose(got.mesh.triangles, m.mesh.triangles, atol=1e-6)
    assert got.mesh.is_watertight
    p, _, part = got.sample_points(100, np.random.default_rng(0))
    p0, _, part0 = m.sample_points(100, np.random.default_rng(0))
    np.testing.assert_array_equal(part, part0)
    np.testing.assert_allclose(p, p0, atol=1e-6)


def test_load_object_default_names_and_mass(models, tmp_path):
    m = models["large_can"]
    save_object(m, tmp_path / "can.ply", tmp_path / "can.npy")
    got = load_object(tmp_path / "can.ply", tmp_path / "can.npy", density=1000.0)
    assert got.part_names == ("part_0", "part_1", "part_2")
    assert got.mass == pytest.approx(1000.0 * m.volume)


def test_load_object_rejects_bad_label_files(models, tmp_path):
    m = models["sponge"]
    mesh_path = tmp_path / "sponge.ply"
    m.mesh.export(mesh_path)
    n = len(m.mesh.faces)

    np.save(tmp_path / "short.npy", m.face_part[:-1])
    with pytest.raises(ValueError, match=rf"{n - 1} part labels for a mesh with {n} faces"):
        load_object(mesh_path, tmp_path / "short.npy")

    np.save(tmp_path / "float.npy", m.face_part.astype(float))
    with pytest.raises(ValueError, match="integer"):
        load_object(mesh_path, tmp_path / "float.npy")

    (tmp_path / "missing.json").write_text(json.dumps({"top": [0, 1], "rest": [2, 3]}))
    with pytest.raises(ValueError, match="have no part"):
        load_object(mesh_path, tmp_path / "missing.json")

    (tmp_path / "range.json").write_text(json.dumps({"all": list(range(n + 1))}))
    with pytest.raises(ValueError, match=f"lists face {n}, but the mesh has {n} faces"):
        load_object(mesh_path, tmp_path / "range.json")

    (tmp_path / "twice.json").write_text(json.dumps({"a": list(range(n)), "b": [0]}))
    with pytest.raises(ValueError, match="listed more than once"):
        load_object(mesh_path, tmp_path / "twice.json")

    (tmp_path / "labels.txt").write_text("0 1 2")
    with pytest.raises(ValueError, match=r"unsupported part-label format '\.txt'"):
        load_object(mesh_path, tmp_path / "labels.txt")
    with pytest.raises(ValueError, match="unsupported part-label format"):
        save_object(m, tmp_path / "x.ply", tmp_path / "x.csv")


def test_load_object_accepts_a_plain_trimesh_export(tmp_path):
    mesh = trimesh.creation.box((0.1, 0.2, 0.3))
    mesh.export(tmp_path / "b.off")
    labels = {"lower": [i for i, c in enumerate(mesh.triangles_center) if c[2] < 0],
              "upper": [i for i, c in enumerate(mesh.triangles_center) if c[2] >= 0]}
    (tmp_path / "b.json").write_text(json.dumps(labels))
    got = load_object(tmp_path / "b.off", tmp_path / "b.json", name="brick", mass=2.0)
    assert got.name == "brick" and got.mass == 2.0 and got.part_names == ("lower", "upper")
    assert len(got.collision) == 1 and got.collision[0].volume == pytest.approx(0.006)


@pytest.mark.parametrize("name", NAMES)
def test_sizes_follow_the_size_keywords(name):
    """The documented table repeats the default keywords (``top_diameter=0.080`` documents a
    0.080 m wide cup), so matching it shows little on its own: built with every length keyword
    × 1.25, each documented extent must grow × 1.25 too (a builder with a hard-coded size, or a
    keyword it ignores, fails here)."""
    spec = CATALOGUE[name]
    scaled = {k: 1.25 * v for k, v in spec.defaults.items()
              if isinstance(v, float) and not isinstance(v, bool)}
    got = make_object(name, **scaled).extents
    for axis, want in enumerate(spec.nominal_extents):
        if want is not None:
            assert got[axis] == pytest.approx(1.25 * want, abs=max(0.002, 0.03 * 1.25 * want)), \
                (name, axis, got[axis], 1.25 * want)
