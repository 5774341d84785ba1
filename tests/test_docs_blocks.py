"""scripts/docs_blocks.py: every generated block of the docs rewritten from committed artefacts."""

import json
from pathlib import Path

import pytest
from script_modules import load_script

docs_blocks = load_script("docs_blocks")

RENDERER = '''
import json
from pathlib import Path

def total(archive: Path) -> str:
    figures = json.loads((archive / "figures.json").read_text())
    return f"total {sum(figures.values()):.1f} s, from `{archive}`"

def table(archive: Path) -> str:
    rows = json.loads((archive / "figures.json").read_text())
    lines = ["| what | s |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows.items())]
    return "\\n".join(["<!-- NAME:begin -->", *lines, "<!-- NAME:end -->"])

DOC_BLOCKS = [(PAGE, "NAME-total", total, "docs/runs/ARCHIVE"),
              (PAGE, "NAME", table, "docs/runs/ARCHIVE")]
'''


def _repo(tmp_path: Path) -> Path:
    """A repository with two scripts declaring blocks, one that must not be imported, two
    pages and their archives."""
    (tmp_path / "scripts").mkdir(parents=True)
    (tmp_path / "docs").mkdir()
    for name, page, archive, figures in (("alpha", "docs/alpha.md", "a", {"x": 1.5, "y": 2}),
                                         ("beta", "README.md", "b", {"z": 4.25})):
        (tmp_path / "scripts" / f"bench_{name}.py").write_text(
            RENDERER.replace("NAME", name).replace("PAGE", repr(page))
            .replace("ARCHIVE", archive))
        (tmp_path / "docs" / "runs" / archive).mkdir(parents=True)
        (tmp_path / "docs" / "runs" / archive / "figures.json").write_text(json.dumps(figures))
        (tmp_path / page).write_text(
            f"# {name}\n\nprose before\n<!-- {name}-total:begin -->\nold\n"
            f"<!-- {name}-total:end -->\n\n<!-- {name}:begin -->\n| stale |\n"
            f"<!-- {name}:end -->\nprose after\n")
    (tmp_path / "scripts" / "heavy.py").write_text('raise RuntimeError("imported")\n')
    return tmp_path


def test_every_script_s_blocks_are_rewritten_and_the_rest_kept(tmp_path, capsys):
    root = _repo(tmp_path)
    assert docs_blocks.main([], root=root) == 0
    alpha = (root / "docs" / "alpha.md").read_text()
    assert alpha == ("# alpha\n\nprose before\n<!-- alpha-total:begin -->\n"
                     "total 3.5 s, from `docs/runs/a`\n<!-- alpha-total:end -->\n\n"
                     "<!-- alpha:begin -->\n| what | s |\n|---|---|\n| x | 1.5 |\n| y | 2 |\n"
                     "<!-- alpha:end -->\nprose after\n")
    readme = (root / "README.md").read_text()
    assert "total 4.2 s, from `docs/runs/b`" in readme and "| z | 4.25 |" in readme
    assert "stale" not in readme and readme.endswith("<!-- beta:end -->\nprose after\n")
    assert "4 block(s) rewritten in 2 page(s)" in capsys.readouterr().out
    assert docs_blocks.main(["--check"], root=root) == 0  # regenerating changes nothing
    assert docs_blocks.main([], root=root) == 0 and (root / "docs" / "alpha.md").read_text() \
        == alpha


def test_check_names_each_block_that_would_change_and_writes_nothing(tmp_path, capsys):
    root = _repo(tmp_path)
    assert docs_blocks.main([], root=root) == 0
    (root / "docs" / "runs" / "a" / "figures.json").write_text(json.dumps({"x": 9, "y": 2}))
    before = (root / "docs" / "alpha.md").read_text()
    capsys.readouterr()
    assert docs_blocks.main(["--check"], root=root) == 1
    err = capsys.readouterr().err
    assert "docs/alpha.md: alpha-total (scripts/bench_alpha.py from docs/runs/a)" in err
    assert "docs/alpha.md: alpha (scripts/bench_alpha.py" in err and "README.md" not in err
    assert (root / "docs" / "alpha.md").read_text() == before


@pytest.mark.parametrize(("page_text", "message"), [
    ("no markers at all\n", "markers are missing"),
    ("<!-- alpha:begin -->\n<!-- alpha:end -->\n<!-- alpha:end -->\n", "markers are duplicated"),
    ("<!-- alpha:end -->\n<!-- alpha:begin -->\n", "ends before it begins"),
])
def test_a_page_without_one_ordered_pair_of_markers_is_refused(tmp_path, capsys, page_text,
                                                                message):
    root = _repo(tmp_path)
    page = root / "docs" / "alpha.md"
    page.write_text("<!-- alpha-total:begin -->\n<!-- alpha-total:end -->\n" + page_text)
    readme = (root / "README.md").read_text()
    assert docs_blocks.main([], root=root) == 2
    err = capsys.readouterr().err
    assert "docs/alpha.md: block 'alpha'" in err
    assert message in err
    assert (root / "README.md").read_text() == readme  # nothing written when one block fails
    assert page.read_text().startswith("<!-- alpha-total:begin -->\n<!-- alpha-total:end -->")


def test_a_missing_archive_or_page_is_named(tmp_path, capsys):
    root = _repo(tmp_path)
    (root / "docs" / "runs" / "b" / "figures.json").unlink()
    (root / "docs" / "runs" / "b").rmdir()
    assert docs_blocks.main(["--check"], root=root) == 2
    assert "the archive folder docs/runs/b does not exist" in capsys.readouterr().err
    root = _repo(tmp_path / "second")
    (root / "README.md").unlink()
    assert docs_blocks.main([], root=root) == 2
    assert "the page README.md does not exist" in capsys.readouterr().err


def test_a_block_claimed_by_two_scripts_or_a_malformed_entry_is_refused(tmp_path, capsys):
    root = _repo(tmp_path)
    twin = (root / "scripts" / "bench_alpha.py").read_text()
    (root / "scripts" / "bench_gamma.py").write_text(twin)
    assert docs_blocks.main(["--list"], root=root) == 2
    err = capsys.readouterr().err
    assert "declared by both scripts/bench_alpha.py and scripts/bench_gamma.py" in err
    (root / "scripts" / "bench_gamma.py").write_text('DOC_BLOCKS = [("README.md", "beta")]\n')
    assert docs_blocks.main([], root=root) == 2
    assert "bench_gamma.py: DOC_BLOCKS entry ('README.md', 'beta') is not" in \
        capsys.readouterr().err


def test_absolute_paths_inside_the_repository_are_taken_outside_ones_refused(tmp_path, capsys):
    root = _repo(tmp_path)
    script = root / "scripts" / "bench_beta.py"
    script.write_text(script.read_text().replace('"docs/runs/b"', f'"{root}/docs/runs/b"'))
    assert docs_blocks.main([], root=root) == 0
    assert "from `docs/runs/b`" in (root / "README.md").read_text()
    script.write_text(script.read_text().replace(f'"{root}/docs/runs/b"', '"/elsewhere/b"'))
    assert docs_blocks.main([], root=root) == 2
    assert "must lie in the repository" in capsys.readouterr().err


def test_a_renderer_that_fails_is_named_with_its_error(tmp_path, capsys):
    root = _repo(tmp_path)
    (root / "docs" / "runs" / "a" / "figures.json").write_text("{not json")
    assert docs_blocks.main([], root=root) == 2
    err = capsys.readouterr().err
    assert "docs/alpha.md: alpha-total (scripts/bench_alpha.py from docs/runs/a)" in err
    assert "JSONDecodeError" in err


def test_the_repository_s_blocks_regenerate_unchanged():
    """Every generated block of README and docs/ is what its committed artefacts render."""
    blocks = docs_blocks.discover()
    names = {(str(b.page), b.name) for b in blocks}
    assert {("README.md", "pipeline-results"),
            ("docs/experiments.md", "execution-results")} <= names
    pages, changed = docs_blocks.regenerate()
    assert not changed, "run scripts/docs_blocks.py: " + "; ".join(map(str, changed))
    assert pages == {}
