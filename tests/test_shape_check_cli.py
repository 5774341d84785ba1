"""`python -m skillprior.apps.shape_check`: its rows are explained on the console, and a wrong
file or task name is one clear line (argparse's error, exit status 2), not a traceback."""

from __future__ import annotations

import json

import pytest

from skillprior.apps.shape_check import main
from skillprior.sim.teach.shape_check import HEADER


def test_the_rows_come_under_a_header_and_end_in_json(capsys):
    assert main(["place", "--planned", "2", "--shuffles", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == HEADER and "shuffled" in HEADER and "beyond" in HEADER
    assert [line.split()[:3] for line in lines[1:4]] == [["demos", "place", c] for c in "xyz"]
    assert set(json.loads(lines[-1])["demos"]) == {"rule", "objects", "distractors", "all"}


@pytest.mark.parametrize("args, named", [
    (["nothing_here/place.h5"], "nothing_here/place.h5: no such file"),
    (["pours", "--planned", "2"], "unknown task 'pours'; known: place, push"),
])
def test_a_wrong_file_or_task_is_one_error_line(args, named, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert f"error: {named}" in err and "Traceback" not in err
