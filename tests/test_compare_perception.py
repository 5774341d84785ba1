"""scripts/compare_perception.py: the truth-free perception's page blocks come from the
committed artefacts alone, and regenerating them changes nothing."""

import json
from pathlib import Path

import pytest
from script_modules import load_script

compare = load_script("compare_perception")
ROOT = Path(__file__).resolve().parents[1]


def _block(text: str, name: str) -> str:
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    assert text.count(begin) == 1 and text.count(end) == 1, name
    return text.split(begin)[1].split(end)[0].strip("\n")


@pytest.mark.parametrize("entry", compare.DOC_BLOCKS, ids=lambda e: e[1])
def test_the_committed_block_is_the_rendered_one(entry, monkeypatch):
    page, name, render, archive = entry
    monkeypatch.chdir(ROOT)  # the blocks render from repository-relative paths
    assert (ROOT / archive).is_dir(), archive
    assert _block((ROOT / page).read_text(), name) == render(Path(archive)).strip("\n")


def test_the_perception_table_shows_the_archived_figures(monkeypatch):
    monkeypatch.chdir(ROOT)
    result = json.loads((ROOT / compare.ARCHIVE / "perception.json").read_text())
    text = compare.render_perception(compare.ARCHIVE)
    table = text.split("\n\n")[0]  # the first table: every task and mode
    rows = [r for r in table.splitlines() if r.startswith("| ") and "---" not in r][1:]
    assert len(rows) == 2 * (len(result["tasks"]) + 1)  # both modes per task, and over all
    for task, entry in result["tasks"].items():
        free = next(r for r in rows if r.startswith(f"| {task} (") and "truth-free" in r)
        cells = [c.strip() for c in free.strip("|").split("|")]
        seg, role = entry["truth_free"]["segmentation_iou"], \
            entry["truth_free"]["segmentation_iou_by_role"]
        assert cells[2] == f"{seg:.3f} ({role['table']:.2f} / {role['held']:.2f})"
        # the IoU over all objects is a frame-weighted mean of the two roles' IoUs
        assert min(role.values()) <= seg <= max(role.values())
        assert cells[-1] == f"{entry['truth_free']['mean_part_iou']:.3f}"
        assert cells[3].split(" / ")[1] == \
            f"{entry['truth_free']['table']['tracking_error_mm_p95']:.2f}"


def test_generation_times_from_serial_and_worker_log_lines(tmp_path):
    log = tmp_path / "generate.log"
    log.write_text(
        "[t][skillprior.sim.teach.generate][INFO] - place: 15 demos in 26.7 s, of which the "
        "head Kinect's perception 10.2 s (median 0.7 s per demo)\n"
        "[t][skillprior.sim.teach.generate][INFO] - wrote outputs/d/push.h5 (push, 546.8 s in "
        "its worker)\n")
    assert compare.generation_times(log) == {
        "place": {"wall_s": 26.7, "demos": 15, "perception_s": 10.2,
                  "perception_s_median_per_demo": 0.7},
        "push": {"wall_s": 546.8}}


def test_a_page_without_the_block_is_refused():
    with pytest.raises(ValueError, match="truth-free-perception:begin"):
        compare.replace_block("no markers here", "truth-free-perception", "x")
    text = "a\n<!-- b:begin -->\nold\n<!-- b:end -->\nz"
    assert compare.replace_block(text, "b", "new") == "a\n<!-- b:begin -->\nnew\n<!-- b:end -->\nz"


def _demo(seed: int, hand: float, pose: float = 0.0):
    from types import SimpleNamespace

    import numpy as np

    obj = SimpleNamespace(pose=np.full((4, 7), pose), points=np.zeros((5, 3)))
    return SimpleNamespace(seed=seed, hand_pos=np.full((4, 3), hand),
                           joint_pos=np.zeros((4, 7)), objects={"o1": obj})


def test_same_demos_names_each_demo_that_differs_and_what():
    from types import SimpleNamespace

    a = SimpleNamespace(demos=[_demo(1, 0.0), _demo(2, 0.0), _demo(3, 0.0)])
    b = SimpleNamespace(demos=[_demo(1, 0.0), _demo(2, 0.1), _demo(3, 0.0, pose=1.0)])
    assert compare.same_demos(a, a) == {"demos": 3, "identical": 3, "differing": []}
    assert compare.same_demos(a, b) == {
        "demos": 3, "identical": 1,
        "differing": [{"demo": 1, "differs": ["hand"]}, {"demo": 2, "differs": ["true_poses"]}]}
    rejected = SimpleNamespace(attrs={"demos": [{"rejections": {"perception": 2}},
                                                {"rejections": {}},
                                                {"rejections": {"perception": 1, "table": 1}}]})
    assert compare.rejections(rejected) == {"perception": 3, "table": 1}
