"""The documentation site builds with warnings as errors (broken links and anchors included)."""

import fnmatch
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_build_strict(tmp_path):
    mkdocs = Path(sys.executable).parent / "mkdocs"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([str(mkdocs), "build", "--strict", "-d", str(tmp_path / "site")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / "site" / "concepts" / "index.html").is_file()
    api = (tmp_path / "site" / "api" / "ssvs" / "index.html").read_text()
    assert "select_features" in api  # the reference is generated from the docstrings


# Repository paths the README and the docs cite: backticked spans (commands included) and link
# targets. A path of the package's own folders (`sim/execute/physx_arm.py`) lies under skillprior/.
_ROOTS = "skillprior|conf|scripts|docs|examples|tests"
_PACKAGE = ("sim|perception|data|learn|skill|ssvs|prior|dmp|features|robot|runs|reports|"
            "experiments|apps")
_PATH = re.compile(rf"(?<![\w./<-])((?:{_ROOTS})/[\w.*/-]*[\w*/])")
_PACKAGE_PATH = re.compile(rf"(?<![\w./<-])((?:{_PACKAGE})/[\w*/-]*\.py)\b")


def _tracked() -> set[str]:
    """The repository's files (git's index; the file system where this is no git checkout)."""
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True,
                             check=True, timeout=60).stdout.decode()
        files = {f for f in out.split("\0") if f}
    except (OSError, subprocess.SubprocessError):
        files = set()
    return files or {str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()
                     and ".venv" not in p.parts and "outputs" not in p.parts}


def _exists(path: str, files: set[str]) -> bool:
    path = path.rstrip("/")
    if any(c in path for c in "*?["):
        return any(fnmatch.fnmatch(f, path) for f in files)
    return path in files or any(f.startswith(path + "/") for f in files)


def cited_paths(text: str) -> set[str]:
    """The repository paths ``text`` cites in backticks (repository-relative; the links are
    checked from their page)."""
    spans = re.findall(r"`([^`\n]+)`", text)
    found = set()
    for span in spans:
        # a file (it has an extension) or a folder (a trailing /), not a name such as a column's
        found.update(p for p in _PATH.findall(span)
                     if p.endswith("/") or "." in p.rsplit("/", 1)[1])
        found.update("skillprior/" + p for p in _PACKAGE_PATH.findall(span))
    return found


def test_cited_repository_paths_exist():
    files = _tracked()
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    missing = []
    for page in pages:
        text = page.read_text()
        for path in sorted(cited_paths(text)):
            if not _exists(path, files):
                missing.append(f"{page.relative_to(ROOT)}: `{path}`")
        for link in re.findall(r"\]\(([^)\s]+)\)", text):  # relative links, from the page
            target = link.split("#", 1)[0]
            if not target or re.match(r"[a-z]+:", target):
                continue
            rel = (page.parent / target).resolve().relative_to(ROOT).as_posix()
            if not _exists(rel, files):
                missing.append(f"{page.relative_to(ROOT)}: link {link}")
    assert not missing, "paths cited but not in the repository:\n" + "\n".join(missing)


_IGNORED_PATH = re.compile(r"(?<![\w./<-])(outputs/[\w.*/<>-]*[\w*/>])")
_DATED = re.compile(r"/\d{4}-\d{2}-\d{2}(?:/|$)")


def _git_ignored(paths: set[str]) -> set[str]:
    """The paths of ``paths`` git ignores; where this is no git checkout, those under
    ``outputs/`` but not under one of .gitignore's ``!outputs/...`` exceptions."""
    if not paths:
        return set()
    try:
        done = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", "--stdin"],
                              input="\n".join(sorted(paths)), capture_output=True, text=True,
                              timeout=60)
        if done.returncode in (0, 1):
            return set(done.stdout.split())
    except (OSError, subprocess.SubprocessError):
        pass
    ignore = ROOT / ".gitignore"
    kept = [line[1:].rstrip("/") for line in (ignore.read_text().splitlines()
                                              if ignore.is_file() else [])
            if line.startswith("!outputs/")]
    return {p for p in paths if p.startswith("outputs/")
            and not any(p == k or p.startswith(k + "/") for k in kept)}


def ignored_evidence(text: str) -> set[str]:
    """The git-ignored paths ``text`` shows as evidence: link and image targets, and backticked
    paths that name one run (after "from", or holding a dated folder such as Hydra's
    ``outputs/pipeline/<date>/<time>``). A command's or a default's path (``data_dir=outputs/
    data``, "writes under `outputs/`") is an instruction, not evidence."""
    found = set()
    for link in re.findall(r"\]\(([^)\s]+)\)", text):
        target = link.split("#", 1)[0]
        if target.startswith("outputs/"):
            found.add(target)
    for m in re.finditer(r"(from\s+)?`([^`\n]+)`", text):
        for path in _IGNORED_PATH.findall(m.group(2)):
            if "<" in path:  # a placeholder: where a command writes
                continue
            if m.group(1) or _DATED.search(path):
                found.add(path)
    return _git_ignored(found)


def test_the_docs_show_no_ignored_run_folder_as_evidence():
    """Figures and tables cite the committed artefacts under docs/runs/, never a run folder a
    reader's checkout does not have (docs/runs/ itself: the archives record where they came
    from)."""
    pages = [p for p in sorted((ROOT / "docs").rglob("*.md"))
             if "runs" not in p.relative_to(ROOT / "docs").parts[:1]]
    cited = {f"{p.relative_to(ROOT)}: {path}" for p in pages
             for path in ignored_evidence(p.read_text())}
    assert not cited, "git-ignored run folders cited as evidence:\n" + "\n".join(sorted(cited))


def test_ignored_evidence_tells_evidence_from_instructions():
    assert ignored_evidence("table from `outputs/execution_seeds/six`.") == {
        "outputs/execution_seeds/six"}
    assert ignored_evidence("![strip](outputs/strip.png)") == {"outputs/strip.png"}
    assert ignored_evidence("see `outputs/pipeline/2026-12-24/16-15-37/x`") == {
        "outputs/pipeline/2026-12-24/16-15-37/x"}
    assert not ignored_evidence("`data_dir=outputs/data`; writes under `outputs/`; "
                                "`outputs/pipeline/<date>/<time>/`; from `docs/runs/x`")


def test_the_docs_cite_no_file_outside_the_repository():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for page in pages:
        text = page.read_text()
        assert "DESIGN.md" not in text, page
        assert not re.search(r"\]\((?:/|\.\./\.\.)", text), page
