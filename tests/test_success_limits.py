"""Every task's success check at its documented limits: 1 mm (or 1°) inside passes, 1 mm outside
fails.

The limits are the ones each task module's docstring states (the reference, written out here
again, not read from the code); the rollouts are built by hand (``Rollout`` of
:mod:`skillprior.sim.tasks.rollouts`) from object set 0's real meshes, and the measured
quantities are computed here from the mesh vertices and face labels directly (not with
``Geometry``'s helpers, which the checks themselves use). A check that moved a limit, or
measured something else than its docstring says, fails one of the pairs below.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from skillprior.sim.tasks import get_task
from skillprior.sim.tasks.object_geometry import Geometry
from skillprior.sim.tasks.rollouts import Rollout

MM = 1e-3
TABLE_Z = 0.65


@functools.cache
def _models(task: str) -> dict:
    return {slot: c.build() for slot, c in get_task(task).object_sets[0].items()}


def _verts(model, part: str | None = None, R=None) -> np.ndarray:
    """The vertices (rotated by R) of ``part`` (its faces' vertices) or of the whole mesh."""
    R = np.eye(3) if R is None else R
    v = np.asarray(model.mesh.vertices, float)
    if part is not None:
        faces = np.asarray(model.mesh.faces)
        v = v[np.unique(faces[np.asarray(model.face_part) == model.part_names.index(part)])]
    return v @ np.asarray(R).T


def _box(model, part=None, R=None):
    v = _verts(model, part, R)
    return v.min(axis=0), v.max(axis=0)


def _pose(t, R=None) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.eye(3) if R is None else R, t
    return T


def _rx(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _check(task: str, poses: dict, segments: dict | None = None, skill: str | None = None):
    """The task's verdict (its check of ``skill``, default its last: the success check) on a
    rollout whose object poses are ``poses`` (slot → (T, 4, 4) or one (4, 4) held throughout);
    absent slots stay far away."""
    n = max((len(p) for p in poses.values() if np.ndim(p) == 3), default=2)
    full = {}
    for k, slot in enumerate(("o1", "o2", "o3")):
        p = poses.get(slot, _pose([2.0 + k, 2.0, TABLE_Z]))
        full[slot] = np.repeat(p[None], n, axis=0) if np.ndim(p) == 2 else np.asarray(p)
    models = _models(task)
    skills = get_task(task).skills
    rollout = Rollout(hand=np.repeat(np.eye(4)[None], n, axis=0), poses=full,
                      segments=segments or {s: (0, n - 1) for s in skills},
                      geometry={s: Geometry(m) for s, m in models.items()}, table_z=TABLE_Z)
    return get_task(task).judge(skill or skills[-1], rollout)


# -- place: the cup's lowest point within [−5, +15] mm of the can's top, the centre of its bottom
#    within half the top's width of the top's centre -----------------------------------------


def _place(height: float, offset: float):
    m = _models("place")
    can = np.array([0.5, 0.0, TABLE_Z])
    top_lo, top_hi = _box(m["o2"], "top")
    top_c = can + (top_lo + top_hi) / 2
    top_z = can[2] + top_hi[2]
    b_lo, b_hi = _box(m["o1"], "bottom")
    cup_lowest = _box(m["o1"])[0][2]
    cup = np.array([top_c[0] + offset - (b_lo[0] + b_hi[0]) / 2,
                    top_c[1] - (b_lo[1] + b_hi[1]) / 2, top_z + height - cup_lowest])
    return _check("place", {"o1": _pose(cup), "o2": _pose(can)})


def _place_limit() -> float:
    lo, hi = _box(_models("place")["o2"], "top")
    return 0.5 * min(hi[:2] - lo[:2])


@pytest.mark.parametrize("height, ok", [(-4 * MM, True), (-6 * MM, False), (14 * MM, True),
                                        (16 * MM, False), (-8 * MM, False)])
def test_place_height_limits(height, ok):
    assert _place(height, 0.0).ok is ok, _place(height, 0.0).details


@pytest.mark.parametrize("delta, ok", [(-1 * MM, True), (1 * MM, False)])
def test_place_offset_limit(delta, ok):
    verdict = _place(5 * MM, _place_limit() + delta)
    assert verdict.ok is ok, verdict.details


def test_place_names_the_terms_that_failed():
    """A failed place says which of its bands it missed (the execution's ``check: <term>``)."""
    assert _place(5 * MM, 0.0).failed == ()
    assert _place(20 * MM, 0.0).failed == ("height_above_top",)
    assert _place(5 * MM, _place_limit() + MM).failed == ("centre_offset",)
    assert _place(20 * MM, _place_limit() + MM).failed == ("height_above_top", "centre_offset")


# -- push: the block moved along x within 3.75 cm (the push rule's bound: ±3 cm spread + 2.5 ×
#    3 mm noise) of 0.6 × its length along x less the tip's gap to its near face at the push's
#    start, and not sideways (< 1 cm in y, < 5 mm in z) ------------------------------------------


PUSH_BOUND = 0.03 + 2.5 * 0.003


def _push(dx: float, dy: float = 0.0, dz: float = 0.0, gap: float = 0.01):
    """The tool's tip ``gap`` behind the block's near face, then the block moved by (dx, dy,
    dz); returns the verdict and the rule's distance (0.6 L − gap)."""
    m = _models("push")
    start = np.array([0.6, 0.0, TABLE_Z])
    b_lo, b_hi = _box(m["o2"])
    tip = _verts(m["o1"], "tip")
    front = np.array([tip[:, 0].max(), *((tip.min(0) + tip.max(0)) / 2)[1:]])
    tool = _pose(np.array([start[0] + b_lo[0] - gap, 0.0, TABLE_Z + 0.03]) - front)
    block = np.stack([_pose(start), _pose(start + np.array([dx, dy, dz]))])
    nominal = 0.6 * float(b_hi[0] - b_lo[0]) - gap
    return _check("push", {"o1": tool, "o2": block}), nominal


def _push_dx(delta: float, gap: float = 0.01):
    nominal = _push(0.0, gap=gap)[1]
    return _push(nominal + delta, gap=gap)[0]


@pytest.mark.parametrize("delta, gap, ok", [
    (PUSH_BOUND - MM, 0.01, True), (PUSH_BOUND + MM, 0.01, False),
    (-PUSH_BOUND + MM, 0.01, True), (-PUSH_BOUND - MM, 0.01, False),
    (PUSH_BOUND - MM, 0.03, True), (PUSH_BOUND + MM, 0.03, False)])
def test_push_distance_limits(delta, gap, ok):
    verdict = _push_dx(delta, gap)
    assert verdict.ok is ok, verdict.details
    assert ("push_distance" in verdict.failed) is not ok


@pytest.mark.parametrize("dy, dz, ok", [
    (9 * MM, 0, True), (-11 * MM, 0, False), (0, 4 * MM, True), (0, 6 * MM, False)])
def test_push_sideways_limits(dy, dz, ok):
    nominal = _push(0.0)[1]
    verdict = _push(nominal, dy, dz)[0]
    assert verdict.ok is ok, verdict.details


@pytest.mark.parametrize("dx, gap, ok", [
    (21 * MM, 0.10, True), (19 * MM, 0.10, False), (199 * MM, -0.08, True),
    (201 * MM, -0.08, False)])
def test_push_moved_x_limits(dx, gap, ok):
    """The block moved 2 to 20 cm (gaps chosen so that the rule's distance is near each limit:
    a tool that never reached the block, 10 cm behind it, cannot pass by moving nothing)."""
    verdict = _push(dx, gap=gap)[0]
    assert verdict.ok is ok, verdict.details
    assert ("moved_x" in verdict.failed) is not ok


def test_push_5cm_longer_fails():
    """The sabotaged control's push from the teacher's prep state: the tool travels 5 cm
    further than the rule's 0.6 L, and so does the block."""
    verdict = _push_dx(0.05)
    assert verdict.failed == ("push_distance",), verdict.details


# -- tilt: the former side_yneg face points down (within 15°), the box's lowest point within
#    [−5, +15] mm of the table, and its bottom edge on the −y side (its midpoint) less than 2 cm
#    from where it started, in x-y (the box turned about that edge) ------------------------------


def _tilt(error_deg: float, lowest: float, slide=(0.0, 0.0)):
    """The box standing square, then turned by 90° + ``error_deg`` about x, its lowest point
    ``lowest`` above the table and its bottom −y edge's midpoint moved by ``slide`` (x, y)."""
    box = _models("tilt")["o1"]
    lo, hi = _box(box)
    start = _pose([0.6, 0.0, TABLE_Z - lo[2]])
    edge_local = np.array([(lo[0] + hi[0]) / 2, lo[1], lo[2]])  # the edge's midpoint
    edge = start[:3, 3] + edge_local
    R = _rx(90.0 + error_deg)  # 90° about x takes the −y face's normal to −z
    t = edge + np.array([*slide, 0.0]) - R @ edge_local
    t[2] = TABLE_Z + lowest - _box(box, None, R)[0][2]
    return _check("tilt", {"o1": np.stack([start, _pose(t, R)])})


@pytest.mark.parametrize("error, lowest, ok", [
    (14.0, 5 * MM, True), (16.0, 5 * MM, False), (-14.0, 5 * MM, True), (0.0, -4 * MM, True),
    (0.0, -6 * MM, False), (0.0, 14 * MM, True), (0.0, 16 * MM, False)])
def test_tilt_limits(error, lowest, ok):
    assert _tilt(error, lowest).ok is ok, _tilt(error, lowest).details


@pytest.mark.parametrize("slide, ok", [
    ((19 * MM, 0.0), True), ((21 * MM, 0.0), False), ((0.0, -19 * MM), True),
    ((0.0, -21 * MM), False), ((-0.05, 0.0), False)])
def test_tilt_edge_slide_limit(slide, ok):
    verdict = _tilt(0.0, 0.0, slide)
    assert verdict.ok is ok, verdict.details
    assert ("edge_slide" in verdict.failed) is not ok


def test_tilt_carried_5cm_along_x_fails():
    """The sabotaged control's tilt: the hand carries the box 5 cm along x as it turns it (the
    face is down and on the table, only the edge slid)."""
    verdict = _tilt(0.0, 0.0, (0.05, 0.0))
    assert verdict.failed == ("edge_slide",), verdict.details
    assert abs(verdict.details["edge_slide"] - 0.05) < 1e-9


# -- cut_prep: the blade's edge −5 mm to 4 cm above the cut region's top, the blade's centre
#    inside the cut region's box in x and y. cut: the blade's edge within 8 mm of the table while
#    over the cut region (boxes overlap in x and y), and from where its edge goes below the cut
#    region's top to the end it draws back along −x by at least ¼ of the blade's length --------


def _cut_prep(clearance: float, off=(0.0, 0.0)):
    """The knife at rest, its edge ``clearance`` over the cut region's top, its blade's centre
    ``off`` (x, y) from the cut region's centre."""
    m = _models("cut")
    banana = np.array([0.6, 0.0, TABLE_Z])
    r_lo, r_hi = _box(m["o2"], "middle")
    bl_lo, bl_hi = _box(m["o1"], "blade")
    centre = banana + (r_lo + r_hi) / 2 + np.array([*off, 0.0]) - (bl_lo + bl_hi) / 2
    centre[2] = banana[2] + r_hi[2] + clearance - bl_lo[2]
    return _check("cut", {"o1": _pose(centre), "o2": _pose(banana)}, skill="cut_prep")


def _half_region() -> np.ndarray:
    lo, hi = _box(_models("cut")["o2"], "middle")
    return (hi - lo)[:2] / 2


@pytest.mark.parametrize("clearance, ok", [(-4 * MM, True), (-6 * MM, False), (39 * MM, True),
                                           (41 * MM, False)])
def test_cut_prep_height_limits(clearance, ok):
    assert _cut_prep(clearance).ok is ok, _cut_prep(clearance).details


@pytest.mark.parametrize("axis, sign, delta, ok", [
    (0, 1, -MM, True), (0, 1, MM, False), (0, -1, -MM, True), (0, -1, MM, False),
    (1, 1, -MM, True), (1, 1, MM, False)])
def test_cut_prep_over_cut_region_limits(axis, sign, delta, ok):
    off = [0.0, 0.0]
    off[axis] = sign * (_half_region()[axis] + delta)
    verdict = _cut_prep(0.015, off)
    assert verdict.ok is ok, verdict.details
    assert ("over_cut_region" in verdict.failed) is not ok


def test_cut_prep_5cm_along_x_fails():
    """The sabotaged control's prep: the blade 5 cm beyond the cut region (still over the
    banana's body, which the blade's box overlaps)."""
    verdict = _cut_prep(0.015, (0.05, 0.0))
    assert verdict.failed == ("over_cut_region",), verdict.details


def _cut(edge: float, gap_x: float, draw_extra: float = 0.01, gap_y: float | None = None):
    """The knife held above, then its edge just inside the cut region's top, then one frame at
    ``edge`` above the table, its blade's box ``gap_x`` beyond the cut region's box in x
    (negative: overlapping; likewise ``gap_y`` in y, None: centred) and drawn back from the frame
    before by ¼ of the blade's length + ``draw_extra``."""
    m = _models("cut")
    banana = np.array([0.6, 0.0, TABLE_Z])
    r_lo, r_hi = _box(m["o2"], "middle")
    bl_lo, bl_hi = _box(m["o1"], "blade")
    x = banana[0] + r_hi[0] + gap_x - bl_lo[0]
    y = banana[1] + (r_lo[1] + r_hi[1]) / 2 - (bl_lo[1] + bl_hi[1]) / 2
    if gap_y is not None:
        y = banana[1] + r_hi[1] + gap_y - bl_lo[1]
    back = 0.25 * (bl_hi - bl_lo)[0] + draw_extra
    low = _pose([x, y, TABLE_Z + edge - bl_lo[2]])
    inside = _pose([x + back, y, banana[2] + r_hi[2] - MM - bl_lo[2]])
    high = _pose([x + back, y, TABLE_Z + 0.1 - bl_lo[2]])
    return _check("cut", {"o1": np.stack([high, inside, low]), "o2": _pose(banana)})


@pytest.mark.parametrize("edge, gap_x, ok", [
    (7 * MM, -5 * MM, True), (9 * MM, -5 * MM, False), (0.0, -1 * MM, True),
    (0.0, 1 * MM, False)])
def test_cut_limits(edge, gap_x, ok):
    assert _cut(edge, gap_x).ok is ok, _cut(edge, gap_x).details


@pytest.mark.parametrize("gap_y, ok", [(-MM, True), (MM, False)])
def test_cut_over_cut_region_in_y(gap_y, ok):
    verdict = _cut(0.0, -0.01, gap_y=gap_y)
    assert verdict.ok is ok, verdict.details


@pytest.mark.parametrize("extra, ok", [(MM, True), (-MM, False)])
def test_cut_draw_back_limit(extra, ok):
    verdict = _cut(0.0, -0.01, extra)
    assert verdict.ok is ok, verdict.details
    assert ("draw_back" in verdict.failed) is not ok


def test_cut_without_draw_back_fails():
    """The sabotaged control's cut from the teacher's prep state: the short knife's draw-back
    (½ its blade) minus 5 cm is none; a chop straight down fails only on the draw-back."""
    verdict = _cut(0.0, -0.01, -0.25 * _blade_length())
    assert verdict.failed == ("draw_back",), verdict.details
    assert abs(verdict.details["draw_back"]) < 1e-9


def _blade_length() -> float:
    lo, hi = _box(_models("cut")["o1"], "blade")
    return float((hi - lo)[0])


# -- pour: tilted more than 110° from upright, the opening's centre inside the rim (at least 5 mm
#    inside the bowl opening's radius) and 0 to 6 cm above the rim --------------------------------


def _pour(tilt: float, inset: float, above: float):
    """Bottle tilted by ``tilt``° about x, its opening's centre ``inset`` inside the bowl
    opening's radius (along x) and ``above`` over the rim's top."""
    m = _models("pour")
    bowl = np.array([0.6, 0.0, TABLE_Z])
    rim_lo, rim_hi = _box(m["o2"], "rim")
    rim_c = bowl + (rim_lo + rim_hi) / 2
    radius = 0.25 * float((rim_hi - rim_lo)[0] + (rim_hi - rim_lo)[1])
    R = _rx(tilt)
    o_lo, o_hi = _box(m["o1"], "opening", R)
    mouth = (o_lo + o_hi) / 2
    t = np.array([rim_c[0] + radius - inset, rim_c[1], bowl[2] + rim_hi[2] + above]) - mouth
    return _check("pour", {"o1": _pose(t, R), "o2": _pose(bowl)})


@pytest.mark.parametrize("tilt, inset, above, ok", [
    (111.0, 0.03, 0.02, True), (109.0, 0.03, 0.02, False),
    (130.0, 6 * MM, 0.02, True), (130.0, 4 * MM, 0.02, False),
    (130.0, 0.03, 1 * MM, True), (130.0, 0.03, -1 * MM, False),
    (130.0, 0.03, 59 * MM, True), (130.0, 0.03, 61 * MM, False)])
def test_pour_limits(tilt, inset, above, ok):
    verdict = _pour(tilt, inset, above)
    assert verdict.ok is ok, verdict.details


# -- wipe_prep: the sponge's bottom within [−8, +10] mm of the surface's top, its centre over the
#    surface, its face's near edge less than 2 cm from 1 cm inside the surface's near edge.
#    wipe: all through wipe the sponge's bottom within [−8, +10] mm of the surface's top, its
#    centre over the surface, it travels at least half the free length, and its face's near edge
#    at the start and far edge at the end are less than 2 cm from 1 cm inside the surface's near
#    and far edge ---------------------------------------------------------------------------


MARGIN = 0.01  # wipe: where the task puts the face's edges, inside the surface's edges (m)
TOL = 0.02  # the shared position tolerance (m)


def _sponge_at(face_near_x: float, height: float, cy: float) -> np.ndarray:
    """The sponge's pose with its bottom face's near (−x) edge at ``face_near_x``, its lowest
    point ``height`` above the board's top, the face centred on ``cy`` in y."""
    m = _models("wipe")
    b_lo, b_hi = _box(m["o1"], "bottom")
    top_hi = _box(m["o2"], "top")[1]
    return _pose([face_near_x - b_lo[0], cy - (b_lo[1] + b_hi[1]) / 2,
                  TABLE_Z + top_hi[2] + height - _box(m["o1"])[0][2]])


def _wipe(heights, near: float = MARGIN, far: float = MARGIN, travel: float | None = None,
          overhang: float | None = None):
    """Sponge frames at ``heights`` above the board's top, from the face's near edge ``near``
    inside the board top's near edge to its far edge ``far`` inside the far edge (``travel``:
    instead, the face centre's travel from the start; ``overhang``: instead, the last frame's
    face centre that far beyond the far edge)."""
    m = _models("wipe")
    board = np.array([0.6, 0.0, TABLE_Z])
    top_lo, top_hi = _box(m["o2"], "top")
    b_lo, b_hi = _box(m["o1"], "bottom")
    face = (b_hi - b_lo)[0]
    start = board[0] + top_lo[0] + near
    end = board[0] + top_hi[0] - far - face
    if travel is not None:
        end = start + travel
    xs = np.linspace(start, end, len(heights))
    if overhang is not None:
        xs[-1] = board[0] + top_hi[0] + overhang - face / 2
    cy = board[1] + (top_lo[1] + top_hi[1]) / 2
    frames = [_sponge_at(x, h, cy) for x, h in zip(xs, heights, strict=True)]
    return _check("wipe", {"o1": np.stack(frames), "o2": _pose(board)})


def _wipe_prep(height: float, near: float = MARGIN):
    m = _models("wipe")
    board = np.array([0.6, 0.0, TABLE_Z])
    top_lo, top_hi = _box(m["o2"], "top")
    sponge = _sponge_at(board[0] + top_lo[0] + near, height,
                        board[1] + (top_lo[1] + top_hi[1]) / 2)
    return _check("wipe", {"o1": sponge, "o2": _pose(board)}, skill="wipe_prep")


def _free_length() -> float:
    lo, hi = _box(_models("wipe")["o2"], "top")
    return float((hi - lo)[0] - _models("wipe")["o1"].extents[0])


@pytest.mark.parametrize("heights, ok", [
    ((0.0, -7 * MM, 0.0), True), ((0.0, -9 * MM, 0.0), False),
    ((0.0, 9 * MM, 0.0), True), ((0.0, 11 * MM, 0.0), False)])
def test_wipe_height_limits(heights, ok):
    verdict = _wipe(heights)
    assert verdict.ok is ok, verdict.details


@pytest.mark.parametrize("extra, ok", [(MM, True), (-MM, False)])
def test_wipe_travel_limit(extra, ok):
    verdict = _wipe((0.0, 0.0, 0.0), travel=0.5 * _free_length() + extra)
    assert ("travel" in verdict.failed) is not ok, verdict.details


def test_wipe_centre_beyond_the_far_edge_fails():
    verdict = _wipe((0.0, 0.0, 0.0), overhang=MM)
    assert "inside" in verdict.failed, verdict.details


@pytest.mark.parametrize("which, edge, ok", [
    ("near", MARGIN + TOL - MM, True), ("near", MARGIN + TOL + MM, False),
    ("near", MARGIN - TOL + MM, True), ("near", MARGIN - TOL - MM, False),
    ("far", MARGIN + TOL - MM, True), ("far", MARGIN + TOL + MM, False),
    ("far", MARGIN - TOL + MM, True), ("far", MARGIN - TOL - MM, False)])
def test_wipe_end_to_end_limits(which, edge, ok):
    verdict = _wipe((0.0, 0.0, 0.0), **{which: edge})
    assert verdict.ok is ok, verdict.details
    term = "near_edge_at_start" if which == "near" else "far_edge_at_end"
    assert (term in verdict.failed) is not ok


def test_wipe_5cm_beyond_fails():
    """The sabotaged control's wipe: the stroke ends 5 cm further along x than the task's, the
    face 4 cm over the far edge (its centre still over the board)."""
    verdict = _wipe((0.0, 0.0, 0.0), far=MARGIN - 0.05)
    assert verdict.failed == ("far_edge_at_end",), verdict.details


@pytest.mark.parametrize("height, near, ok", [
    (-7 * MM, MARGIN, True), (-9 * MM, MARGIN, False), (9 * MM, MARGIN, True),
    (11 * MM, MARGIN, False), (0.0, MARGIN + TOL - MM, True), (0.0, MARGIN + TOL + MM, False),
    (0.0, MARGIN - TOL + MM, True), (0.0, MARGIN - TOL - MM, False)])
def test_wipe_prep_limits(height, near, ok):
    verdict = _wipe_prep(height, near)
    assert verdict.ok is ok, verdict.details


def test_wipe_prep_5cm_in_fails():
    """The sabotaged control's prep: the sponge put down 5 cm further in than the task's."""
    verdict = _wipe_prep(0.0, MARGIN + 0.05)
    assert verdict.failed == ("near_edge_inside",), verdict.details


def test_the_near_misses_are_near():
    """The cases above are the near misses they claim: each measured number (the check's own
    details) is within 1.5 mm of its limit (guards the construction, not the check)."""
    assert abs(_place(5 * MM, _place_limit() - MM).details["centre_offset"]
               - _place_limit()) < 1.5 * MM
    assert abs(_place(-6 * MM, 0.0).details["height_above_top"] + 5 * MM) < 1.5 * MM
    d = _push_dx(PUSH_BOUND + MM, 0.03).details
    assert abs(d["gap_at_start"] - 0.03) < 1e-9 and abs(d["push_bound"] - PUSH_BOUND) < 1e-12
    assert abs(d["moved_x"] - d["push_nominal"] - PUSH_BOUND) < 1.5 * MM
    assert abs(_tilt(0.0, 16 * MM).details["lowest_above_table"] - 15 * MM) < 1.5 * MM
    assert abs(_tilt(16.0, 5 * MM).details["face_down_error_deg"] - 15.0) < 1.5
    assert abs(_cut(9 * MM, -5 * MM).details["edge_above_table"] - 8 * MM) < 1.5 * MM
    d = _pour(130.0, 4 * MM, 0.02).details
    assert abs(d["mouth_offset"] - (d["bowl_radius"] - 5 * MM)) < 1.5 * MM
    assert abs(_pour(130.0, 0.03, 61 * MM).details["mouth_above_rim"] - 0.06) < 1.5 * MM
    d = _wipe((0.0, 0.0, 0.0), travel=0.5 * _free_length() - MM).details
    assert abs(d["travel"] - 0.5 * d["free_length"]) < 1.5 * MM
    d = _wipe((0.0, 0.0, 0.0), near=MARGIN + TOL + MM, far=MARGIN - TOL - MM).details
    assert abs(d["near_edge_at_start"] - (MARGIN + TOL)) < 1.5 * MM
    assert abs(d["far_edge_at_end"] - (MARGIN - TOL)) < 1.5 * MM
    assert abs(_wipe_prep(0.0, MARGIN + TOL + MM).details["near_edge_inside"]
               - (MARGIN + TOL)) < 1.5 * MM
    assert abs(_tilt(0.0, 0.0, (21 * MM, 0.0)).details["edge_slide"] - 0.02) < 1.5 * MM
    assert abs(_cut_prep(41 * MM).details["blade_above_cut_region"] - 0.04) < 1.5 * MM
    d = _cut(0.0, -0.01, -MM).details
    assert abs(d["draw_back"] - d["draw_back_needed"]) < 1.5 * MM
    assert abs(d["draw_back_needed"] - 0.25 * _blade_length()) < 1e-9
