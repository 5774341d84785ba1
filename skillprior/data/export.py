"""Export a task file to one of the field's formats, atomically.

``export_task(data, fmt, out, overwrite=False, points=512, seed=0, valid_share=0.1,
progress=True) -> ExportSummary`` reads the task file ``data`` (a path: a missing file, or one
that is not a task file, raises `DatasetError` naming it), writes it as ``fmt`` (one of
:data:`FORMATS`: ``"robomimic"``, one HDF5 file, :mod:`.export_robomimic`; ``"lerobot"``, a
LeRobot v3.0 directory, :mod:`.export_lerobot`) next to ``out`` under a hidden temporary name,
fsyncs it, then renames it onto ``out``. A crash leaves nothing half-written under ``out`` (at
most a hidden ``.<name>.<pid>.<hex>.tmp`` beside it). An existing ``out`` raises
`FileExistsError` unless ``overwrite``. Units, frames and the quaternion order are
:mod:`.export_frames`'s.
"""

from __future__ import annotations

import os
import secrets
import shutil
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path

from skillprior.data.demonstration import TaskData
from skillprior.data.hdf5 import read_task

__all__ = ["FORMATS", "ExportSummary", "export_task"]

FORMATS = ("robomimic", "lerobot")


@dataclass
class ExportSummary:
    """What an export wrote."""

    format: str
    out: Path
    demos: int
    frames: int
    keys: list[str] = field(default_factory=list)  # observation keys / LeRobot features
    size_bytes: int = 0

    def lines(self) -> list[str]:
        """A human summary, one fact a line."""
        return [f"wrote {self.out} ({self.format})",
                f"  demos:  {self.demos}", f"  frames: {self.frames}",
                f"  keys:   {', '.join(self.keys)}",
                f"  size:   {self.size_bytes / 2**20:.2f} MiB ({self.size_bytes} bytes)"]


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        with suppress(FileNotFoundError):
            path.unlink()


def _fsync_dir(directory: Path) -> None:
    with suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_tree(path: Path) -> None:
    """fsync every file under ``path`` (or the file itself) and its directories."""
    files = [path] if path.is_file() else [p for p in path.rglob("*") if p.is_file()]
    for p in files:
        with open(p, "rb") as f:
            os.fsync(f.fileno())
    if path.is_dir():
        for d in [path, *(p for p in path.rglob("*") if p.is_dir())]:
            _fsync_dir(d)


def _place(tmp: Path, out: Path, overwrite: bool) -> None:
    """Rename ``tmp`` onto ``out``; an old ``out`` (``overwrite``) is moved aside first, then
    removed, so ``out`` is always either the old export or the new one, never a mixture."""
    old = None
    if out.exists() or out.is_symlink():
        if not overwrite:
            raise FileExistsError(f"{out}: exists (pass overwrite=true to replace it)")
        old = out.parent / f".{out.name}.{os.getpid()}.{secrets.token_hex(4)}.old"
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)
        raise
    _fsync_dir(out.parent)
    if old is not None:
        _remove(old)


def export_task(data: str | os.PathLike | TaskData, fmt: str, out: str | os.PathLike, *,
                overwrite: bool = False, points: int = 512, seed: int = 0,
                valid_share: float = 0.1, progress: bool = True,
                source: str | None = None) -> ExportSummary:
    """Export the task file ``data`` (a path, or a `TaskData` already read) as ``fmt`` to
    ``out`` (see the module docstring); ``points`` per object cloud, resampled from ``seed``;
    ``valid_share`` of the demos in robomimic's ``mask/valid``."""
    if fmt not in FORMATS:
        raise ValueError(f"format: unknown format {fmt!r}; the formats are {', '.join(FORMATS)}")
    if isinstance(points, bool) or not isinstance(points, int) or points < 1:
        raise ValueError(f"points: must be an integer >= 1, got {points!r}")
    if not 0 <= valid_share < 1:
        raise ValueError(f"valid_share: must be in [0, 1), got {valid_share!r}")
    out = Path(out)
    if (out.exists() or out.is_symlink()) and not overwrite:
        raise FileExistsError(f"{out}: exists (pass overwrite=true to replace it)")
    if isinstance(data, TaskData):
        task, source = data, source or data.task
    else:
        task, source = read_task(data), source or Path(data).name
    if not task.demos:
        raise ValueError(f"{source}: holds no demos; nothing to export")
    if fmt == "robomimic":
        from skillprior.data.export_robomimic import write_robomimic as write
    else:
        from skillprior.data.export_lerobot import write_lerobot as write
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        keys = write(task, tmp, points=points, seed=seed, valid_share=valid_share,
                     progress=progress, source=source)
        _fsync_tree(tmp)
        _place(tmp, out, overwrite)
    except BaseException:
        _remove(tmp)
        raise
    return ExportSummary(format=fmt, out=out, demos=len(task.demos),
                         frames=sum(d.time.shape[0] for d in task.demos), keys=keys,
                         size_bytes=_size(out))
