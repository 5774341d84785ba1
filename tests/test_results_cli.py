"""`python -m skillprior.apps.results`: a source that is not a directory, or holds no
run, is refused naming it (exit 2) instead of "aggregating" nothing into a new aggregate/."""

from __future__ import annotations

import json

import pytest

from skillprior.apps.results import main
from skillprior.reports.results import aggregate


@pytest.mark.parametrize("kind, named", [("typo", "no such directory"),
                                         ("data", "holds no runs")])
def test_a_source_without_runs_is_refused(tmp_path, capsys, kind, named):
    source = tmp_path / kind  # a mistyped sweep folder, or the task files' folder
    if kind == "data":
        source.mkdir()
        (source / "place.h5").write_bytes(b"")
    with pytest.raises(SystemExit) as exit_:
        main([str(source)])
    assert exit_.value.code == 2
    assert f"error: {source}: {named}" in capsys.readouterr().err
    assert not (source / "aggregate").exists()  # nothing written, no folder made
    with pytest.raises((FileNotFoundError, ValueError), match=named):
        aggregate(source, plots=False)


def test_a_failed_run_is_still_aggregated_as_partial(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "failure.json").write_text(json.dumps({"error": "ValueError: boom"}))
    agg = aggregate(run, plots=False)
    assert agg["partial"] and (run / "aggregate" / "results.md").is_file()
