"""scripts/shuffled_labels.py: its bad input is refused with the reason (the control itself is
tests/test_world_priors.py's, on a rendered world; its figures on the main job's files are
docs/runs/shuffled_labels, checked by tests/test_experiments_page.py)."""

import json
from pathlib import Path

import pytest
from script_modules import load_script

shuffled_labels = load_script("shuffled_labels")
ROOT = Path(__file__).resolve().parents[1]


def test_missing_task_files_are_named(tmp_path, capsys):
    (tmp_path / "place.h5").write_bytes(b"")
    assert shuffled_labels.main(["--data-dir", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "push.h5" in err and "place.h5" not in err
    assert not (tmp_path / "o").exists()


def test_no_repetitions_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        shuffled_labels.main(["--data-dir", str(tmp_path), "--out", str(tmp_path),
                              "--repetitions", "0"])


def test_the_committed_control_scores_every_skill_of_the_six_tasks():
    result = json.loads((ROOT / "docs/runs/shuffled_labels/shuffled_labels.json").read_text())
    assert result["settings"]["tasks"] == list(shuffled_labels.TASKS)
    assert len(result["settings"]["skills"]) == 9
    for scores in (result["true"]["meta"], result["true"]["uniform"],
                   result["shuffled"]["meta"]):
        assert set(scores) == set(shuffled_labels.SCORES)
        assert all(0.0 <= v <= 1.0 for v in scores.values())
