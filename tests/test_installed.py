"""The installed commands: the wheel, installed into a fresh venv, runs without the checkout.

The wheel is built from a copy of the package's files and installed with ``--no-deps``; the
dependencies come from this interpreter's site-packages through a ``.pth`` line (a directory a
``.pth`` line adds has its own ``.pth`` files left unread, so the editable install's finder stays
off; the other ones are copied, e.g. cmeel's). Every command then runs from an empty directory.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from skillprior.experiments.registry import REGISTRY

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
HYDRA_APPS = {"run", "generate", "evaluate", "train", "experiment", "synthetic", "import",
              "export"}

pytestmark = pytest.mark.slow


def test_every_app_has_a_command():
    apps = {p.stem for p in (ROOT / "skillprior" / "apps").glob("*.py")} - {"__init__"}
    assert {target.split(":")[0] for target in COMMANDS.values()} == {
        f"skillprior.apps.{app}" for app in apps}
    assert COMMANDS["skillprior-run"] == "skillprior.apps.pipeline:main"


def _run(args, cwd: Path, env: dict, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> tuple[Path, dict]:
    """A fresh venv with the wheel installed (its bin/), and the environment to run it in."""
    tmp = tmp_path_factory.mktemp("installed")
    src = tmp / "src"  # the build writes build/ beside its sources: a copy keeps the checkout clean
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for name in ("skillprior", "conf"):
        shutil.copytree(ROOT / name, src / name, symlinks=True, ignore=ignore)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SKILLPRIOR_ROOT")}
    check = {"check": True, "capture_output": True, "timeout": 300, "env": env}
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "-w", str(tmp / "wheel"), str(src)], **check)
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(tmp / "venv")], **check)
    python = tmp / "venv" / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet",
                    "--no-deps", "--no-index", *map(str, (tmp / "wheel").glob("*.whl"))],
                   **check)
    purelib = Path(sysconfig.get_paths()["purelib"])
    fresh = Path(subprocess.run([str(python), "-c", "import sysconfig; "
                                 "print(sysconfig.get_paths()['purelib'])"],
                                text=True, **check).stdout.strip())
    lines = [str(purelib)] + [line for pth in sorted(purelib.glob("*.pth"))
                              if not pth.name.startswith("__editable__")
                              and pth.name != "distutils-precedence.pth"
                              for line in pth.read_text().splitlines()]
    (fresh / "dependencies.pth").write_text("\n".join(lines) + "\n")
    env["PATH"] = f"{tmp / 'venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    (tmp / "cwd").mkdir()
    return tmp, env


def test_the_package_and_its_configs_come_from_the_wheel(venv):
    tmp, env = venv
    proc = _run(["python", "-c", "import skillprior, skillprior.conf; "
                 "print(skillprior.__file__); print(skillprior.conf.__file__)"], tmp / "cwd", env)
    assert proc.returncode == 0, proc.stderr
    for path in proc.stdout.split():
        assert Path(path).resolve().is_relative_to((tmp / "venv").resolve()), path
    assert str(ROOT) not in proc.stdout


def test_every_command_shows_its_help(venv):
    tmp, env = venv
    with ThreadPoolExecutor(2) as pool:
        procs = dict(zip(COMMANDS, pool.map(
            lambda c: _run([c, "--help"], tmp / "cwd", env), COMMANDS), strict=True))
    for command, proc in procs.items():
        assert proc.returncode == 0, f"{command} --help:\n{proc.stderr[-3000:]}"
        if command.removeprefix("skillprior-") in HYDRA_APPS:
            assert "== Configuration groups ==" in proc.stdout, command
    experiments = procs["skillprior-experiment"].stdout
    for name, entry in REGISTRY.items():
        assert f"{name}  " in experiments and entry.description in experiments, name
    assert not (tmp / "cwd" / "outputs").exists()  # --help writes nothing


def test_the_synthetic_demo_runs(venv):
    tmp, env = venv
    proc = _run(["skillprior-synthetic", "n_earlier=3", "ssvs.num_samples=100", "ssvs.warmup=20",
                 "ssvs.num_chains=1"], tmp / "cwd", env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    last = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(last) == {"meta", "uniform", "skill_path"}
    skill = tmp / "cwd" / last["skill_path"]
    assert skill.is_file()
    assert skill.resolve().is_relative_to((tmp / "cwd" / "outputs" / "synthetic").resolve())
