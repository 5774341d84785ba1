"""The README's learning-core quick start runs as written (in a fresh process, in a tmp dir)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def readme_block(heading: str) -> str:
    """The first python block under README.md's ``heading``."""
    section = (REPO / "README.md").read_text().split(heading, 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S)[1]


@pytest.mark.slow
def test_the_learning_core_quick_start_runs(tmp_path):
    code = readme_block("### The learning core on a synthetic world")
    check = ("\nassert skill.components == ['x', 'y', 'z'] and res.selected.shape == prior.shape"
             "\nassert float(theta.offset) < 0  # calibrated: below the balanced set's rate"
             "\nprint('quick start ok')\n")
    proc = subprocess.run([sys.executable, "-c", code + check], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "quick start ok" in proc.stdout and (tmp_path / "skill.pt").is_file()
