"""scripts/world_page.py: the world page's tables come from docs/runs/world/ and agree with the
code and with the main job's own run."""

import json
from pathlib import Path

import pytest
from script_modules import load_script

page_script = load_script("world_page")
ROOT = Path(__file__).resolve().parents[1]
ARCHIVE = ROOT / page_script.WORLD


def test_the_committed_structure_is_the_tasks_declared_structure():
    from skillprior.sim.tasks import declared_structure

    committed = json.loads((ARCHIVE / "structure.json").read_text())
    assert committed == json.loads(json.dumps(declared_structure(page_script.TASKS))), (
        "the tasks changed: run scripts/world_page.py --archive-structure, then "
        "scripts/docs_blocks.py")


def test_the_evaluation_s_part_iou_is_the_main_job_s():
    """The main job's parts stage scores single-view models and tracked poses the same way."""
    tracked = json.loads((ARCHIVE / "evaluate-single_view_tracked.json").read_text())
    main = json.loads((ROOT / "docs/runs/main_job/metrics.json").read_text())
    assert tracked["inputs"] == "single_view_tracked"
    assert tracked["mean_part_iou"] == pytest.approx(main["parts"]["mean_part_iou"], abs=1e-9)


def test_the_blocks_render_from_the_archive_alone(tmp_path):
    import shutil

    copy = tmp_path / page_script.WORLD
    shutil.copytree(ARCHIVE, copy)
    page = (ROOT / page_script.PAGE).read_text()
    for _, name, render, _ in page_script.DOC_BLOCKS:
        body = render(copy).replace(str(copy), str(page_script.WORLD))
        begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
        assert page.split(begin, 1)[1].split(end, 1)[0].strip() == body.strip(), name


def test_an_evaluation_of_other_inputs_is_refused(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").write_text(json.dumps({"mode": "oracle", "inputs": "fused_true",
                                                  "per_task": {}}))
    with pytest.raises(ValueError, match="not a grabcut evaluation"):
        page_script.archive_evaluate(run, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_an_evaluation_in_any_folder_is_dated_by_when_it_finished(tmp_path):
    """The date is when the run wrote its metrics, not read from the folder's name (a
    ``hydra.run.dir=`` of the user's choosing is not ``<date>/<time>``)."""
    import os

    run = tmp_path / "my_eval"
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "overrides.yaml").write_text("- data=/somewhere/else\n- hydra.run.dir=x\n")
    metrics = run / "metrics.json"
    metrics.write_text(json.dumps({"mode": "grabcut", "inputs": "single_view_tracked",
                                   "per_task": {t: {} for t in page_script.TASKS},
                                   "tasks": {"place": "detail"}}))
    os.utime(metrics, (1798000000, 1798000000))  # 2026-12-23 04:26:40 UTC
    out = page_script.archive_evaluate(run, tmp_path / "out")
    entry = json.loads((out / "run.json").read_text())["runs"]["single_view_tracked"]
    assert entry == {"date": "2026-12-23 04:26:40 UTC",
                     "command": "python -m skillprior.apps.evaluate data=outputs/data"}
    assert "tasks" not in json.loads((out / "evaluate-single_view_tracked.json").read_text())
