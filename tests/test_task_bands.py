"""The tasks' check bands (skillprior.sim.tasks.outcomes.Band): one statement of each limit, which
the checks judge with and the refinement's reward reads."""

import math

import numpy as np
import pytest

from skillprior.sim.tasks import TASK_NAMES, get_task
from skillprior.sim.tasks.object_geometry import Geometry, place_pose
from skillprior.sim.tasks.outcomes import Band, Ref, band_terms
from skillprior.sim.tasks.place import PlaceTask
from skillprior.sim.tasks.rollouts import Rollout
from skillprior.sim.world.objects import make_object

# The checks' comparisons as written before the bands (commit c167b28): an independent
# statement of every term, to compare the declared bands with.
REFERENCE = {
    "place": lambda d: {"height_above_top": -0.005 <= d["height_above_top"] <= 0.015,
                        "centre_offset": d["centre_offset"] <= d["offset_limit"],
                        "rests_on_target": bool(d["rests_on_target"])},
    "push_prep": lambda d: {"gap_to_block": -0.003 <= d["gap_to_block"] <= 0.03,
                            "lateral_inside": -d["lateral_inside"] <= -0.005,
                            "above_block_bottom": d["above_block_bottom"] >= 0.005,
                            "below_block_top": d["below_block_top"] >= 0.005},
    "push": lambda d: {"moved_x": 0.02 <= d["moved_x"] <= 0.20,
                       "push_distance": abs(d["moved_x"] - d["push_nominal"]) <= d["push_bound"],
                       "moved_y": abs(d["moved_y"]) < 0.01, "moved_z": abs(d["moved_z"]) < 0.005,
                       "tool_touched_block": bool(d["tool_touched_block"])},
    "tilt": lambda d: {"face_down_error_deg": d["face_down_error_deg"] < 15.0,
                       "lowest_above_table": -0.005 <= d["lowest_above_table"] <= 0.015,
                       "edge_slide": d["edge_slide"] < 0.02},
    "cut_prep": lambda d: {"blade_above_cut_region": -0.005 <= d["blade_above_cut_region"] <= 0.04,
                           "centre_outside_x": d["centre_outside_x"] <= 0.0,
                           "centre_outside_y": d["centre_outside_y"] <= 0.0},
    "cut": lambda d: {"over_cut_region": bool(d["over_cut_region"]),
                      "edge_above_table": d["edge_above_table"] <= 0.008,
                      "draw_back": d["draw_back"] >= d["draw_back_needed"]},
    "pour": lambda d: {"tilt_deg": d["tilt_deg"] > 110.0,
                       "mouth_offset": d["mouth_offset"] <= d["bowl_radius"] - 0.005,
                       "mouth_above_rim": 0.0 <= d["mouth_above_rim"] <= 0.06,
                       "share_in_bowl": d["share_in_bowl"] >= 0.5},
    "wipe_prep": lambda d: {"height_above_surface": -0.008 <= d["height_above_surface"] <= 0.010,
                            "over_surface": bool(d["over_surface"]),
                            "near_edge_inside": abs(d["near_edge_inside"] - 0.01) < 0.02},
    "wipe": lambda d: {"min_height": d["min_height"] >= -0.008,
                       "max_height": d["max_height"] <= 0.010, "inside": bool(d["inside"]),
                       "travel": d["travel"] >= 0.5 * d["free_length"],
                       "near_edge_at_start": abs(d["near_edge_at_start"] - 0.01) < 0.02,
                       "far_edge_at_end": abs(d["far_edge_at_end"] - 0.01) < 0.02,
                       "contact_fraction": d["contact_fraction"] >= 0.9},
}
# the numbers a check computes and compares against (a band edge's Ref), drawn first
REFS = {"offset_limit": (0.01, 0.05), "push_nominal": (0.02, 0.15), "push_bound": (0.005, 0.03),
        "draw_back_needed": (0.01, 0.05), "bowl_radius": (0.03, 0.08),
        "free_length": (0.05, 0.3)}


def _skills():
    return [(name, s) for name in TASK_NAMES for s in get_task(name).skills]


def _draw(bands, rng):
    """Details for ``bands``: refs uniform, each band's number on an edge, one ulp either side
    of it, or uniform around the band."""
    d = {k: float(rng.uniform(*r)) for k, r in REFS.items()}
    for b in bands:
        if b.unit == "flag":
            d[b.detail] = float(rng.integers(0, 2))
            continue
        edges = [e for e in b.edges(d) if e is not None]
        if b.detail in d and b.detail not in REFS and rng.random() < 0.5:
            continue  # a second band on the same number (push's moved_x): keep the first draw
        e = float(rng.choice(edges))
        kind = rng.integers(0, 4)
        d[b.detail] = (e, float(np.nextafter(e, -np.inf)), float(np.nextafter(e, np.inf)),
                       e + float(rng.normal(0.0, 0.05)))[kind]
    return d


@pytest.mark.parametrize(("task", "skill"), _skills())
def test_bands_judge_as_the_checks_did(task, skill):
    bands = get_task(task).check_bands(skill)
    assert {b.term for b in bands} == set(REFERENCE[skill]({k: 0.0 for k in _all(bands)}))
    rng = np.random.default_rng(sum(map(ord, skill)))
    flips = 0
    for _ in range(3000):
        d = _draw(bands, rng)
        got, want = band_terms(bands, d), REFERENCE[skill](d)
        assert got == want, (d, got, want)
        flips += not all(want.values())
    assert 300 < flips < 3000, "the draws sit on both sides of the limits"


def _all(bands):
    return {b.detail for b in bands} | set(REFS)


def test_band_forms_and_errors():
    d = {"v": 0.25, "c": 0.75, "t": 0.5}  # exact in binary: the edges are hit exactly
    assert Band("v", 0.0, 0.25).holds(d) and not Band("v", 0.0, 0.25, strict=True).holds(d)
    assert Band("v", high=Ref("c", 0.5, -0.125)).holds(d)  # 0.5 * 0.75 - 0.125 = 0.25
    assert not Band("v", Ref("c", 1.0, -0.375)).holds(d)  # 0.375 > 0.25
    assert Band("v", centre=Ref("c"), tol=Ref("t")).holds(d)  # |0.25 - 0.75| <= 0.5
    assert not Band("v", centre=Ref("c"), tol=Ref("t"), strict=True).holds(d)
    assert Band("v", centre=Ref("c"), tol=Ref("t")).edges(d) == (0.25, 1.25)
    assert Band("w", 0.0, quantity="v").detail == "v"
    with pytest.raises(KeyError, match="no 'missing'"):
        Band("v", high=Ref("missing")).holds(d)
    with pytest.raises(KeyError, match="no 'x'"):
        Band("x", 0.0).holds(d)
    with pytest.raises(ValueError, match="unit must be one of"):
        Band("v", 0.0, unit="metres")
    with pytest.raises(ValueError, match="no edge"):
        Band("v")
    with pytest.raises(ValueError, match="not both"):
        Band("v", 0.0, centre=0.0, tol=1.0)
    with pytest.raises(ValueError, match="go together"):
        Band("v", centre=0.0)
    with pytest.raises(KeyError, match=r"no band for term\(s\) \['nope'\]"):
        band_terms((Band("v", 0.0),), d, only=("nope",))
    assert band_terms((Band("v", 0.0), Band("u", 0.0)), d) == {"v": True}  # u not reported


def test_every_skill_declares_its_bands():
    for task, skill in _skills():
        t = get_task(task)
        assert t.check_bands(skill) == t.bands[skill]
    with pytest.raises(ValueError, match="unknown skill 'juggle'"):
        get_task("push").check_bands("juggle")

    class Unbanded(PlaceTask):
        bands = {}  # noqa: RUF012

    with pytest.raises(ValueError, match=r"place: no bands declared for skill\(s\) \['place'\]"):
        Unbanded().check()


def _place_rollout(height: float, table_z: float = 0.65) -> Rollout:
    """A cup standing ``height`` above a large can's top (poses held for 3 samples)."""
    cup, can = make_object("cup", handle=False), make_object("large_can")
    g = {"o1": Geometry(cup), "o2": Geometry(can)}
    T_can = place_pose(can, 0.7, 0.0, 0.3, table_z)
    top = g["o2"].bounds(T_can)[1][2]
    T_cup = place_pose(cup, 0.7, 0.0, 0.0, top + height)
    return Rollout(hand=np.repeat(np.eye(4)[None], 3, axis=0),
                   poses={"o1": np.repeat(T_cup[None], 3, axis=0),
                          "o2": np.repeat(T_can[None], 3, axis=0)},
                   segments={"place": (0, 2)}, geometry=g, table_z=table_z)


def test_the_check_judges_with_its_declared_bands():
    """One source: a task whose band is changed judges by the changed band."""
    r = _place_rollout(0.008)
    ok = PlaceTask().success(r)
    assert ok and ok.details["height_above_top"] == pytest.approx(0.008, abs=1e-9)
    assert not PlaceTask().success(_place_rollout(0.02))  # above the 15 mm edge

    class Tight(PlaceTask):
        bands = {"place": (Band("height_above_top", -0.005, 0.005),  # noqa: RUF012
                           *PlaceTask.bands["place"][1:])}

    assert not Tight().success(r)
    assert Tight().success(_place_rollout(0.004))


def test_the_reward_reads_the_tasks_bands():
    from skillprior.experiments.refinement import BANDS, band_margins

    assert dict(BANDS) == {s: get_task(t).check_bands(s) for t, s in _skills()}
    # push: the 2-20 cm range and the distance from the rule's nominal push, each its own term
    m = band_margins("push", {"moved_x": 0.15, "push_nominal": 0.10, "push_bound": 0.04})
    assert m["push_distance"] == pytest.approx(-0.5) and m["moved_x"] == 1.0
    # a non-finite edge (a Ref to +inf) is open: only the other edge counts
    m = band_margins("cut", {"draw_back": 0.01, "draw_back_needed": math.inf})
    assert m["draw_back"] == 0.0
