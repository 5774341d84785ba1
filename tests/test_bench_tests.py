"""scripts/bench_tests.py: the suite's tiers timed as CI runs them, with pytest's counts."""

import json

import pytest
from script_modules import load_script

bench_tests = load_script("bench_tests")

TINY = '''
import os
import pytest

def test_one():
    assert 1 + 1 == 2

def test_two():
    assert "a" < "b"

@pytest.mark.xfail(strict=True, reason="known")
def test_known_failure():
    assert False

@pytest.mark.slow
def test_slow_one():
    assert True

@pytest.mark.cluster
def test_cluster_sees_the_ci_variable():
    assert os.environ.get("SKILLPRIOR_REQUIRE_SLURM") == "1"
'''


def test_summary_counts_reads_pytest_s_last_summary_line():
    out = ("tests/test_x.py ..x\n= 2 failed, 1334 passed, 1 xfailed, 3 deselected, "
           "4 warnings, 1 error in 229.01s (0:03:49) =\n")
    counts = bench_tests.summary_counts(out)
    assert counts == {"passed": 1334, "failed": 2, "errors": 1, "skipped": 0, "xfailed": 1,
                      "xpassed": 0, "deselected": 3}
    with pytest.raises(ValueError, match="no pytest summary line"):
        bench_tests.summary_counts("collected 0 items\n")


@pytest.mark.slow  # two pytest processes with their xdist workers
def test_both_tiers_of_a_tiny_suite_are_timed_and_counted(tmp_path, capsys):
    suite = tmp_path / "suite" / "test_tiny.py"
    suite.parent.mkdir()
    suite.write_text(TINY)
    out = tmp_path / "tests.json"
    result = bench_tests.main(["--out", str(out), "--workers", "1", "--", str(suite)])
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    fast, every = result["tiers"]["fast"], result["tiers"]["all"]
    # the fast tier leaves out the slow and the cluster test (xdist does not count them)
    assert (fast["passed"], fast["xfailed"], fast["failed"], fast["returncode"]) == (2, 1, 0, 0)
    # every test, with CI's SKILLPRIOR_REQUIRE_SLURM=1 (the cluster test reads it)
    assert (every["passed"], every["xfailed"], every["failed"], every["returncode"]) == \
        (4, 1, 0, 0)
    assert "not slow and not cluster" in fast["command"] and "-n 1" in every["command"]
    assert 0 < fast["wall_s"] <= result["total_s"] and result["cpus"] >= 1
    assert len(result["load_average_start"]) == len(result["load_average_end"]) == 3
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["tiers"]["all"]["passed"] == 4


def test_an_unknown_tier_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        bench_tests.main(["--tiers", "fast,quick", "--out", str(tmp_path / "t.json")])
    assert not (tmp_path / "t.json").exists()
