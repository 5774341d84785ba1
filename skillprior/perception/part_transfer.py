"""Extracted parts carried from the demonstrations onto an object seen again in a new scene.

A new scene's objects are instances the demonstrations showed (new combinations of them, new
poses). Their parts are not extracted again (that needs the demonstration's interactions);
each instance's parts are the ones extracted when it was demonstrated — its *prototype*: the
object-frame clouds of the demos that showed it, with their matched part labels — matched onto
the new cloud of the same object in its own frame, point by point (nearest prototype point).

>>> library = PartLibrary({("o1", 0): PartPrototype.union([(points, labels), ...], n_parts=2)})
>>> labels = library.transfer(("o1", 0), new_points)                # (P,) -1 = in no part
>>> labels = library.transfer(("o1", 0), world_points, pose=T)      # world cloud + its pose

Keys are whatever names an instance (the experiment uses (slot, object set)); an instance the
library does not hold raises :class:`UnseenObjectError` naming it and the ones it holds.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


class UnseenObjectError(KeyError):
    """An object instance no demonstration showed: it has no extracted parts to transfer."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class PartPrototype:
    """One instance's extracted parts: points (Q, 3) in its object frame, labels (Q,) int in
    [-1, n_parts) (-1: in no part), and n_parts (the whole not counted)."""

    points: np.ndarray
    labels: np.ndarray
    n_parts: int

    def __post_init__(self) -> None:
        pts, lab = np.asarray(self.points, float), np.asarray(self.labels)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
            raise ValueError(f"prototype points: expected (Q >= 1, 3), got {pts.shape}")
        if lab.shape != (len(pts),):
            raise ValueError(f"prototype labels: expected ({len(pts)},), got {lab.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("prototype points: not all finite")
        if len(lab) and (lab.min() < -1 or lab.max() >= self.n_parts):
            raise ValueError(f"prototype labels: outside [-1, {self.n_parts}) "
                             f"({int(lab.min())}..{int(lab.max())})")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "labels", lab.astype(np.int64))

    @classmethod
    def union(cls, clouds: Sequence[tuple[np.ndarray, np.ndarray]], n_parts: int
              ) -> PartPrototype:
        """The prototype of several demos of one instance: their (points (Q_i, 3), labels
        (Q_i,)) stacked (matched labels mean the same part in every demo)."""
        if not clouds:
            raise ValueError("union: no demo clouds")
        return cls(np.concatenate([np.asarray(p, float) for p, _ in clouds]),
                   np.concatenate([np.asarray(lab) for _, lab in clouds]), int(n_parts))


class PartLibrary:
    """Instance key → :class:`PartPrototype`; :meth:`transfer` labels a new cloud."""

    def __init__(self, prototypes: Mapping[Hashable, PartPrototype]) -> None:
        self.prototypes = dict(prototypes)
        self._trees: dict[Hashable, cKDTree] = {}

    def __contains__(self, key: Hashable) -> bool:
        return key in self.prototypes

    def n_parts(self, key: Hashable) -> int:
        return self._prototype(key).n_parts

    def _prototype(self, key: Hashable) -> PartPrototype:
        try:
            return self.prototypes[key]
        except KeyError:
            raise UnseenObjectError(
                f"object {key!r} was in no demonstration, so it has no extracted parts to "
                f"transfer (seen: {sorted(self.prototypes, key=repr)})") from None

    def transfer(self, key: Hashable, points: np.ndarray, pose: np.ndarray | None = None
                 ) -> np.ndarray:
        """(P,) int64 labels for ``points`` (P, 3) of instance ``key``: each point gets the
        label of its nearest prototype point. ``points`` are in the object frame, or in the
        world with ``pose`` (4, 4), the object's pose there (then brought into its frame)."""
        proto = self._prototype(key)
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
            raise ValueError(f"{key!r}: points: expected (P >= 1, 3), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"{key!r}: points are not all finite")
        if pose is not None:
            T = np.asarray(pose, dtype=np.float64)
            if T.shape != (4, 4):
                raise ValueError(f"{key!r}: pose: expected (4, 4), got {T.shape}")
            pts = (pts - T[:3, 3]) @ T[:3, :3]  # R^T (p - t), row-wise
        if key not in self._trees:
            self._trees[key] = cKDTree(proto.points)
        _, nearest = self._trees[key].query(pts)
        return proto.labels[nearest]
