"""Rewrite every generated block of the docs from the committed run artefacts.

    .venv/bin/python scripts/docs_blocks.py            # rewrite every block (or: make docs-data)
    .venv/bin/python scripts/docs_blocks.py --check    # exit 1 naming each block that would change
    .venv/bin/python scripts/docs_blocks.py --list     # the blocks and where they come from

A table or a timing in the docs sits between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``
in its page and is written by a script of ``scripts/``: each script that renders blocks defines
a module-level ``DOC_BLOCKS = [(page, block_name, render_fn, archive_dir), ...]``, where
``page`` and ``archive_dir`` are repository-relative paths (``archive_dir`` holds the committed
artefacts, e.g. ``docs/runs/main_job``) and ``render_fn(archive_dir: Path) -> str`` returns the
block's text from those artefacts alone (with or without its two marker lines). This command
finds every ``scripts/*.py`` whose text defines ``DOC_BLOCKS`` (no other script is imported),
renders every block with the repository root as the working directory, and writes each page
that changed atomically. Nothing is written unless every block renders: a page without exactly
one ordered pair of a block's markers, a missing page or archive folder, two scripts claiming
one block, or a malformed ``DOC_BLOCKS`` is an error naming it (exit status 2).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import re
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]
_DEFINES = re.compile(r"^DOC_BLOCKS\s*(?::[^=\n]*)?=", re.MULTILINE)


class BlockError(ValueError):
    """A block that cannot be written (the message names the page, the block or the script)."""


class Block(NamedTuple):
    """One generated block: ``page``'s ``name`` block, rendered by ``render(archive)``."""

    page: Path
    name: str
    render: Callable[[Path], str]
    archive: Path
    script: str

    def __str__(self) -> str:
        return f"{self.page}: {self.name} (scripts/{self.script}.py from {self.archive})"


def markers(name: str) -> tuple[str, str]:
    """The begin and end markers of block ``name``."""
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def replace_block(text: str, name: str, body: str, page: str = "the page") -> str:
    """``text`` with block ``name``'s content replaced by ``body`` (given with or without the
    markers); the markers must occur exactly once each, begin before end."""
    begin, end = markers(name)
    nb, ne = text.count(begin), text.count(end)
    if nb != 1 or ne != 1:
        what = "missing" if 0 in (nb, ne) else "duplicated"
        raise BlockError(f"{page}: block {name!r}'s markers are {what} ({begin} {nb}×, "
                         f"{end} {ne}×; exactly one of each needed)")
    if text.index(begin) > text.index(end):
        raise BlockError(f"{page}: block {name!r} ends before it begins")
    body = body.strip("\n")
    if body.startswith(begin) and body.endswith(end):
        body = body[len(begin):len(body) - len(end)].strip("\n")
    if begin in body or end in body:
        raise BlockError(f"{page}: block {name!r}'s rendered text holds its own markers")
    head, rest = text.split(begin)
    tail = rest.split(end, 1)[1]
    return f"{head}{begin}\n{body}\n{end}{tail}" if body else f"{head}{begin}\n{end}{tail}"


def _load(script: Path):
    """``script`` executed as a fresh module (its own folder importable, for its siblings)."""
    name = f"_docs_blocks_{script.stem}"
    spec = importlib.util.spec_from_file_location(name, script)
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(script.parent))
    try:
        sys.modules[name] = module
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(script.parent))
    return module


def _relative(path, root: Path) -> Path:
    """``path`` relative to the repository ``root`` (an absolute path inside it is made so)."""
    path = Path(path)
    if path.is_absolute():
        try:
            return path.resolve().relative_to(root.resolve())
        except ValueError:
            return path
    return path


def discover(root: Path = ROOT) -> list[Block]:
    """Every block the scripts of ``root/scripts`` declare in their ``DOC_BLOCKS``."""
    blocks: dict[tuple[Path, str], Block] = {}
    for script in sorted((root / "scripts").glob("*.py")):
        if script.resolve() == Path(__file__).resolve() or \
                not _DEFINES.search(script.read_text(encoding="utf-8")):
            continue
        entries = getattr(_load(script), "DOC_BLOCKS", None)
        if not isinstance(entries, (list, tuple)):
            raise BlockError(f"scripts/{script.name}: DOC_BLOCKS must be a list of "
                             "(page, block_name, render_fn, archive_dir)")
        for entry in entries:
            if not (isinstance(entry, (list, tuple)) and len(entry) == 4
                    and isinstance(entry[1], str) and callable(entry[2])):
                raise BlockError(f"scripts/{script.name}: DOC_BLOCKS entry {entry!r} is not "
                                 "(page, block_name, render_fn, archive_dir)")
            page, name, render, archive = entry
            block = Block(_relative(page, root), name, render, _relative(archive, root),
                          script.stem)
            if block.page.is_absolute() or block.archive.is_absolute():
                raise BlockError(f"{block}: page and archive_dir must lie in the repository")
            key = (block.page, name)
            if key in blocks:
                raise BlockError(f"{block.page}: block {name!r} is declared by both "
                                 f"scripts/{blocks[key].script}.py and scripts/{script.name}")
            blocks[key] = block
    return list(blocks.values())


@contextlib.contextmanager
def _working_dir(path: Path) -> Iterator[None]:
    before = Path.cwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(before)


def regenerate(root: Path = ROOT, blocks: list[Block] | None = None
               ) -> tuple[dict[Path, str], list[Block]]:
    """The new text of every page that a block changes, and the blocks that change; nothing
    is written. Raises :class:`BlockError` naming the first block that cannot be rendered."""
    with _working_dir(root):
        blocks = discover(root) if blocks is None else blocks
        texts: dict[Path, str] = {}
        changed: list[Block] = []
        for block in blocks:
            if not block.page.is_file():
                raise BlockError(f"{block}: the page {block.page} does not exist")
            if not block.archive.is_dir():
                raise BlockError(f"{block}: the archive folder {block.archive} does not exist")
            old = texts.get(block.page, block.page.read_text(encoding="utf-8"))
            try:
                body = block.render(block.archive)
            except (OSError, KeyError, ValueError) as err:
                raise BlockError(f"{block}: {type(err).__name__}: {err}") from err
            if not isinstance(body, str):
                raise BlockError(f"{block}: render_fn returned {type(body).__name__}, not str")
            new = replace_block(old, block.name, body, str(block.page))
            if new != old:
                changed.append(block)
            texts[block.page] = new
    pages = {page: text for page, text in texts.items()
             if text != (root / page).read_text(encoding="utf-8")}
    return pages, changed


def write_pages(root: Path, pages: dict[Path, str]) -> None:
    """Write each page's new text atomically (a temporary file beside it, then a rename)."""
    for page, text in pages.items():
        path = root / page
        tmp = path.with_name(f".{path.name}.docs_blocks.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)


def main(argv: list[str] | None = None, root: Path = ROOT) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true",
                      help="write nothing; exit 1 naming every block that would change")
    mode.add_argument("--list", action="store_true", help="list the blocks and their sources")
    args = parser.parse_args(argv)
    try:
        if args.list:
            with _working_dir(root):
                for block in discover(root):
                    print(block)
            return 0
        pages, changed = regenerate(root)
    except BlockError as err:
        print(f"docs_blocks: {err}", file=sys.stderr)
        return 2
    if args.check:
        for block in changed:
            print(f"docs_blocks: would change {block}", file=sys.stderr)
        return 1 if changed else 0
    write_pages(root, pages)
    for block in changed:
        print(f"rewrote {block}")
    print(f"docs_blocks: {len(changed)} block(s) rewritten in {len(pages)} page(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
