"""train_from_skills names a bad argument before any sampling starts (issue 13 siblings)."""

from __future__ import annotations

import numpy as np
import pytest

from skillprior.learn.priors import PriorSpec
from skillprior.learn.task_skills import load_skills
from skillprior.learn.training import train_from_skills


@pytest.fixture(scope="module")
def skills(fake_tasks):
    d = fake_tasks(n_per_set=2, seed=0, tasks=["cut", "tilt"])
    return load_skills({t: d / f"{t}.h5" for t in ("cut", "tilt")})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"targets": ["stack"]}, r"^targets: unknown skills \['stack'\]"),
        ({"targets": "cut"}, r"^targets must be a list of skill names"),
        ({"n_demos": 2.5}, r"^n_demos must be an integer >= 1 or None"),
        ({"n_demos": 0}, r"^n_demos must be an integer >= 1 or None"),
        ({"n_demos": 99}, r"^n_demos=99 is more than the task files hold \(demos per skill: "
                          r"\{'cut': \d+\}\); give at most \d+, or null for all"),
        ({"seed": -1}, r"^seed must be an integer >= 0"),
        ({"seed": None}, r"^seed must be an integer >= 0"),
        ({"min_std": -0.1}, r"^min_std must be a finite number >= 0"),
        ({"rtol": float("nan")}, r"^rtol must be a finite number >= 0 or None"),
        ({"export": "yes"}, r"^export must be a bool"),
    ],
)
def test_bad_training_arguments_name_themselves(skills, tmp_path, kwargs, match):
    args = {"targets": ["cut"], "n_demos": None, "seed": 0, "min_std": 0.0, "rtol": None}
    args.update(kwargs)
    targets = args.pop("targets")
    with pytest.raises(ValueError, match=match):
        train_from_skills(skills, targets, PriorSpec("all"), tmp_path, **args)
    assert not list(tmp_path.iterdir())  # nothing written


def test_good_arguments_train(skills, tmp_path):
    res = train_from_skills(skills, ["cut"], PriorSpec("all"), tmp_path, n_demos=np.int64(4),
                            seed=np.int64(1), export=False)
    assert res["skills"] == {"cut": "cut/skill.pt"} and len(res["per_skill"]["cut"]["demos"]) == 4
    assert not (tmp_path / "cut" / "skill.pt2").exists()
