"""The main job's console: a stage's warnings become one line per task, the full list a log."""

import logging
import warnings

import pytest

from skillprior.features import UnmatchedTermWarning
from skillprior.perception import PerceptionWarning
from skillprior.runs.console import NO_TASK, WarningLog, quiet_console, task_of

TASKS = {"place": ("place",), "push": ("push_prep", "push"), "pour": ("pour",)}


def _stage_that_warns():
    """What the parts and experiment stages raise: per object, per rule term (real classes)."""
    for key in ("o2", "o3", "o4"):
        warnings.warn(f"pour: {key} never interacts with another object or the environment "
                      "in 15 of 15 demos, so it has no parts there", PerceptionWarning,
                      stacklevel=2)
    for t in range(2):
        warnings.warn(f"rules['push_prep'][{t}]: ground-truth part 'handle' of o1 is the best "
                      "match of no extracted part, so its feature does not exist; the term "
                      "labels nothing", UnmatchedTermWarning, stacklevel=2)
    warnings.warn("demo has a single object (o1): nothing can interact", PerceptionWarning,
                  stacklevel=2)


def test_task_of_names_the_task_by_its_name_or_a_skill_as_a_word():
    assert task_of("rules['push_prep'][0]: ...", TASKS) == "push"
    assert task_of("pour: o2 never interacts", TASKS) == "pour"
    assert task_of("pouring is not a word match", TASKS) == NO_TASK
    assert task_of("replace o1", TASKS) == NO_TASK  # 'place' inside a word


def test_stage_collects_every_warning_into_one_line_per_task_and_the_logs(tmp_path, capsys):
    root = logging.getLogger()
    job_log = tmp_path / "pipeline.log"
    handler = logging.FileHandler(job_log)
    root.addHandler(handler)
    caught = WarningLog(tmp_path / "run", TASKS)
    try:
        with warnings.catch_warnings(record=True) as escaped:
            warnings.simplefilter("always")
            with caught.stage("parts"):
                _stage_that_warns()
    finally:
        root.removeHandler(handler)
        handler.close()
    assert escaped == []  # nothing reaches the console as a warning
    assert capsys.readouterr() == ("", "")  # nor as a line
    log_path = tmp_path / "run" / "warnings.log"
    assert caught.summary() == [
        f"warnings, push: 2 UnmatchedTermWarning (parts); full list in {log_path}",
        f"warnings, pour: 3 PerceptionWarning (parts); full list in {log_path}",
        f"warnings, {NO_TASK}: 1 PerceptionWarning (parts); full list in {log_path}",
    ]
    full = log_path.read_text().splitlines()
    assert len(full) == 6
    assert sum("never interacts" in ln for ln in full) == 3
    unmatched = "[parts] UnmatchedTermWarning: rules['push_prep']"
    assert sum(ln.startswith(unmatched) for ln in full) == 2
    assert len(job_log.read_text().splitlines()) == 6  # and in the job log (a file handler)


def test_a_warning_seen_by_an_earlier_stage_is_logged_but_counted_once(tmp_path):
    caught = WarningLog(tmp_path, TASKS)
    stages = ("feature_selection (extracted parts)", "goal_prediction (extracted parts)")
    for stage in stages:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            with caught.stage(stage):
                _stage_that_warns()
    lines = caught.summary()
    assert len(lines) == 3 and lines[0].startswith(
        f"warnings, push: 2 UnmatchedTermWarning ({stages[0]}); ")
    assert len((tmp_path / "warnings.log").read_text().splitlines()) == 12 == caught.total


def test_the_filters_in_force_are_kept(tmp_path):
    caught = WarningLog(tmp_path, TASKS)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.simplefilter("ignore", UnmatchedTermWarning)
        with caught.stage("s"):
            _stage_that_warns()
        assert [ln.split(": ")[0] for ln in caught.summary()] == \
            ["warnings, pour", f"warnings, {NO_TASK}"]
        warnings.simplefilter("error", PerceptionWarning)
        with pytest.raises(PerceptionWarning), caught.stage("s2"):
            _stage_that_warns()


def test_quiet_console_keeps_info_in_the_file_only(tmp_path, capsys):
    import sys

    root = logging.getLogger()
    console, file = logging.StreamHandler(sys.stdout), logging.FileHandler(tmp_path / "job.log")
    before = root.level
    root.setLevel(logging.INFO)
    root.addHandler(console)
    root.addHandler(file)
    try:
        with quiet_console():
            logging.getLogger("skillprior.x").info("reusing a.h5")
            logging.getLogger("skillprior.x").warning("recomputing b")
        logging.getLogger("skillprior.x").info("after")
    finally:
        root.removeHandler(console)
        root.removeHandler(file)
        file.close()
        root.setLevel(before)
    assert capsys.readouterr().out.splitlines() == ["recomputing b", "after"]
    assert (tmp_path / "job.log").read_text().splitlines() == ["reusing a.h5", "recomputing b",
                                                              "after"]


def test_console_table_keeps_headings_and_rows_only():
    from skillprior.reports.pipeline import console_table

    table = ("#### A\n\n| h |\n|---|\n| 1 |\n\nnote a\n- world\n#### B\n\n| h |\n| 2 |\n\n"
             "note b\n")
    assert console_table(table) == "#### A\n| h |\n|---|\n| 1 |\n\n#### B\n| h |\n| 2 |"


def test_the_pipeline_drives_its_stages_through_the_warning_log():
    """Each stage of the main job runs inside a WarningLog stage, and the job inside a quiet
    console (a guard against a stage added later without it)."""
    import ast
    import inspect

    import skillprior.apps.pipeline as pipeline
    import skillprior.experiments.pipeline as stages_module

    def names(node):
        return {c.func.id if isinstance(c.func, ast.Name) else c.func.attr
                for c in ast.walk(node) if isinstance(c, ast.Call)
                and isinstance(c.func, ast.Name | ast.Attribute)}

    outer = ast.parse(inspect.getsource(stages_module.run_stages))
    assert {"loaded_once", "_run_stages"} <= names(outer)
    stages = ast.parse(inspect.getsource(stages_module._run_stages))
    assert {"ensure_task_files", "evaluate", "run_experiment"} <= names(stages)
    staged = set()
    for node in ast.walk(stages):
        if isinstance(node, ast.With) and any(
                isinstance(i.context_expr, ast.Call)
                and getattr(i.context_expr.func, "attr", "") == "stage" for i in node.items):
            staged |= names(node)
    assert {"ensure_task_files", "evaluate", "run_experiment"} <= staged
    main = ast.parse(inspect.getsource(pipeline.main))
    assert {"WarningLog", "quiet_console", "run_stages", "summary"} <= names(main)


def _records(experiment, priors, keys, n=3):
    from skillprior.reports.results import RunRecord

    trials = [{"prior": p, "skill": f"s{i}", **{k: 0.5 for k in keys}}
              for p in priors for i in range(n)]
    return [RunRecord("run", [], "complete", "", {"experiment": experiment, "trials": trials})]


def test_the_main_jobs_console_fits_in_40_lines(tmp_path, monkeypatch, capsys):
    """The app's console at the paper's shape (six tasks each warning through two kinds of
    stages, both experiments with both kinds of parts, the default priors), the stages stubbed:
    everything it prints besides progress bars is at most 40 lines, and the last is the JSON."""
    import json
    import sys

    import skillprior.apps.pipeline as pipeline
    from skillprior.reports.pipeline import results_table
    from skillprior.reports.results import aggregate_records
    from skillprior.sim.tasks import TASK_NAMES, get_task

    fs = ("precision", "recall", "accuracy", "accuracy_none", "relevant_minus_prior",
          "irrelevant_minus_prior")
    aggs = {("feature_selection", p): (aggregate_records(_records(
        "feature_selection", ("meta", "uniform"), fs)), f"fs-{p}")
        for p in ("extracted", "oracle")}
    aggs |= {("goal_prediction", p): (aggregate_records(_records(
        "goal_prediction", ("ground_truth", "meta", "uniform", "all"), ("rmse_cm",))), f"gp-{p}")
        for p in ("extracted", "oracle")}
    table = results_table(aggs)

    def stages(cfg, run_dir, caught, compose, ensure_task_files):
        for task in TASK_NAMES:  # dozens of warnings, as a run with extracted parts raises
            skill = get_task(task).skills[0]
            with caught.stage("parts"):
                for k in range(3):
                    warnings.warn(f"{task}: o{k + 1} never interacts", PerceptionWarning,
                                  stacklevel=1)
            for experiment in ("feature_selection", "goal_prediction"):
                with caught.stage(f"{experiment} (extracted parts)"):
                    for t in range(4):
                        warnings.warn(f"rules[{skill!r}][{t}]: ... labels nothing",
                                      UnmatchedTermWarning, stacklevel=1)
        print("part extraction: mean IoU 0.50, mode number of parts 50.0 % of object instances")
        for e in ("feature_selection", "goal_prediction"):
            for p in ("extracted", "oracle"):
                print(f"{e} ({p} parts) done in 1 s; charts in {run_dir}/{e}-{p}/aggregate")
        return table, {"results": {}, "run_dir": str(run_dir)}

    monkeypatch.setattr(pipeline, "run_stages", stages)
    # as under `python -m`: Hydra then finds conf/ from the file, not from the package
    monkeypatch.setitem(vars(pipeline), "__name__", "__main__")
    monkeypatch.setattr(sys, "argv", ["pipeline", f"hydra.run.dir={tmp_path}/run",
                                      "hydra/job_logging=disabled", "hydra/hydra_logging=disabled"])
    with warnings.catch_warnings(record=True) as escaped:
        warnings.simplefilter("always")
        pipeline.main()
    assert not [w for w in escaped
                if issubclass(w.category, PerceptionWarning | UnmatchedTermWarning)]
    out = capsys.readouterr().out.splitlines()
    assert len(out) <= 40, "\n".join(out)
    assert json.loads(out[-1])["run_dir"] == f"{tmp_path}/run"
    assert sum(ln.startswith("warnings, ") for ln in out) == len(TASK_NAMES)
    assert len((tmp_path / "run" / "warnings.log").read_text().splitlines()) == \
        len(TASK_NAMES) * (3 + 2 * 4)
    assert sum(ln.startswith("| extracted |") for ln in out) == 2 + 4  # the table's rows
