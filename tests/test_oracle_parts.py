"""Oracle and extracted parts of task files in the experiments (skillprior.learn.task_skills):
the whole object first, then the affordance parts; extracted parts matched to affordance parts."""

from __future__ import annotations

import types

import numpy as np
import pytest

from skillprior.learn import task_skills as data_mod
from skillprior.learn.task_skills import (
    affordance_definition,
    extracted_parts,
    gt_part_names,
    task_skills,
)
from skillprior.names import WHOLE
from skillprior.sim import fake


@pytest.fixture(scope="module")
def place():
    return fake.fake_task("place", n_per_set=2, n_sets=2)


def test_definition_from_the_file_or_identity(place):
    assert affordance_definition(place) == {"o1": {"tip": ("tip",)}, "o2": {"top": ("top",)},
                                            "o3": {}}
    assert gt_part_names(place) == [(WHOLE, "tip"), (WHOLE, "top"), (WHOLE,)]
    # a file without the attribute: every catalogue part is an affordance part
    other = types.SimpleNamespace(task="place", demos=place.demos, attrs={})
    assert affordance_definition(other)["o2"] == {"top": ("top",), "body": ("body",)}
    with pytest.raises(ValueError, match="affordance_parts must map"):
        affordance_definition(types.SimpleNamespace(task="x", demos=place.demos,
                                                    attrs={"affordance_parts": [1]}))


def test_oracle_features_are_whole_then_affordance_parts(place):
    sd = task_skills(place, "oracle")["place"]
    assert sd.n_features == 30  # 6 · (2 + 2 + 1)
    names = list(sd.feature_names)
    assert names[:6] == [f"{k}_o1_p1_{a}" for k in ("pos", "len") for a in "xyz"]
    demo = place.demos[0]
    s = demo.segments["place"][0]
    hand = demo.hand_pos[s]
    o2 = demo.objects["o2"]
    # the whole o2 (p1) and its top (p2, the catalogue label "top") at the segment start
    from scipy.spatial.transform import Rotation

    w, x, y, z = o2.pose[s, 3:]
    world = Rotation.from_quat([x, y, z, w]).apply(o2.points) + o2.pose[s, :3]
    top = world[o2.gt_part == o2.part_names.index("top")]
    for pts, p in ((world, 1), (top, 2)):
        lo, hi = pts.min(0), pts.max(0)
        for a, axis in enumerate("xyz"):
            j = names.index(f"pos_o2_p{p}_{axis}")
            assert sd.phi[j, 0] == pytest.approx((lo + hi)[a] / 2 - hand[a], abs=1e-12)
            assert sd.phi[names.index(f"len_o2_p{p}_{axis}"), 0] == pytest.approx(
                (hi - lo)[a], abs=1e-12)
    assert sd.relevant()["x"] == ["pos_o2_p2_x"]


def _top_and_body(place, monkeypatch, filled_demo: int | None = None) -> None:
    """Stand in for the part extraction: o2's first part is its top, its second the body; o1
    has none. In ``filled_demo`` the matching filled the top in with the whole o2 (all its
    points but one, which stays the second part)."""
    matched = []
    for i, d in enumerate(place.demos):
        demo = {}
        for k, o in d.objects.items():
            if k == "o2":
                lab = np.where(o.gt_part == o.part_names.index("top"), 0, 1)
                if i == filled_demo:
                    lab = np.zeros(len(o.points), int)
                    lab[0] = 1
                demo[k] = types.SimpleNamespace(labels=lab, n_parts=2,
                                                filled=np.array([i == filled_demo, False]))
            else:
                demo[k] = types.SimpleNamespace(labels=np.full(len(o.points), -1), n_parts=0,
                                                filled=np.zeros(0, bool))
        matched.append(demo)
    monkeypatch.setattr(data_mod, "task_parts", lambda data: types.SimpleNamespace(
        matched=matched))


def test_extracted_parts_are_matched_to_affordance_parts(place, monkeypatch):
    """Known extracted masks: o2's first part is its top, its second the body (in no affordance
    part); o1 has none. The match lists the whole first, then affordance indices or None."""
    _top_and_body(place, monkeypatch)
    parts, match = extracted_parts(place)
    assert match == [[WHOLE], [WHOLE, 1, None], [WHOLE]]
    assert parts[0]["o2"].n_parts == 2 and parts[0]["o1"].n_parts == 0
    # the rule's o2.top terms label the extracted top (p2); o1.tip has no extracted part
    with pytest.warns(UserWarning, match="tip"):
        sd = task_skills(place, "extracted")["place"]
    assert sd.n_features == 6 * (1 + 3 + 1)
    assert sd.relevant()["x"] == ["pos_o2_p2_x"]
    assert "len_o2_p2_z" in sd.relevant()["z"] and not any("o1" in n
                                                           for n in sd.relevant()["z"])

    assert sd.observed is None and sd.n_unobserved == 0  # nothing was filled in


def test_features_of_a_part_the_matching_filled_in_are_unobserved(place, monkeypatch):
    """Demo 1's extraction found no top on o2: the matching filled the part in with the whole
    object (all its points but one, which stays the second part). Those six features are
    unobserved in demo 1; the whole (p1) and every other demo are observed, and imputing from
    the other demos puts their mean there."""
    _top_and_body(place, monkeypatch, filled_demo=1)
    with pytest.warns(UserWarning, match="tip"):
        sd = task_skills(place, "extracted")["place"]
    names = list(sd.feature_names)
    unseen = [f"{k}_o2_p2_{a}" for k in ("pos", "len") for a in "xyz"]
    assert sd.observed.shape == sd.phi.shape and sd.n_unobserved == 6
    for j, n in enumerate(names):
        assert sd.observed[j].tolist() == [n not in unseen or i != 1 for i in range(4)], n
    # the filled values are the whole object's box: len_o2_p2_z is o2's whole height there
    assert sd.phi[names.index("len_o2_p2_z"), 1] == pytest.approx(
        sd.phi[names.index("len_o2_p1_z"), 1], abs=0.002)
    imp = sd.imputed([0, 2, 3])
    for j, n in enumerate(names):
        want = sd.phi[j].copy()
        if n in unseen:
            want[1] = sd.phi[j, [0, 2, 3]].mean()
        np.testing.assert_array_equal(imp.phi[j], want, err_msg=n)
    assert imp.observed is sd.observed and imp.labels is sd.labels
    # a training set without demo 1's neighbours: the mean of those it has
    assert sd.imputed([1, 3]).phi[names.index("len_o2_p2_z"), 1] == sd.phi[
        names.index("len_o2_p2_z"), 3]
