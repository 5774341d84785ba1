"""A learned skill as a torch module: the reformulated DMP with the selected features as amplitudes.

For each component d (e.g. the hand's x, y, z), the effective shape parameters in a scene with
raw object features φ (M,) are v_d = b_d + Σ_j φ_j w_dj (K+1 numbers; w_dj = 0 for features not
selected for d), and the DMP rolls out from the hand's initial position y0. The goal offset
(where the movement comes to rest, relative to y0) is v_d0.

>>> skill = Skill.from_selection(names, ["x", "y", "z"], selection)   # selection batched over D
>>> offset = skill(features)                      # (..., D) goal − y0
>>> t, y = skill.rollout(features, y0, duration)  # (..., T), (..., T, D)
>>> skill.save("skill.pt"); skill = skillprior.load_skill("skill.pt")
>>> export_plan(SkillPlan(skill, duration), "skill.pt2")  # a plain torch program

Eagerly, ``features``, ``y0`` and ``duration`` may also be numpy arrays or plain numbers. A
feature that no component uses is ignored, NaN included (a scene may lack what the skill does
not need); a NaN or infinite value in a used feature raises ``ValueError`` naming it.

A skill is scriptable (``torch.jit.script``) and exportable (``torch.export.export``):
:func:`skillprior.skill.export.export_skill` writes it, with its duration and orientation path,
as one ``torch.export`` program (``skill.pt2``) that a controller runs without skillprior.
"""

import os
import tempfile
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from skillprior.dmp import DMPConstants, check_constants, rollout

FORMAT = "skillprior.skill/1"
_KEYS = ("format", "feature_names", "components", "constants", "num_steps", "metadata",
         "weights", "bias", "selected")


def _is_int(v) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def _names(names, what: str) -> list[str]:
    if isinstance(names, str) or not isinstance(names, list | tuple):
        raise ValueError(f"{what}: expected a list of strings, got {type(names).__name__}")
    names = list(names)
    if not all(isinstance(n, str) and n for n in names):
        raise ValueError(f"{what}: expected non-empty strings, got {names!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"{what} must be unique")
    return names


@torch.jit.unused
def _real_tensor(x, name: str) -> Tensor:
    """Eager only: ``x`` (a tensor, an array or a number) as a real tensor, else ValueError."""
    if not isinstance(x, Tensor):
        try:
            x = torch.as_tensor(np.asarray(x, dtype=np.float64))
        except (TypeError, ValueError, RuntimeError) as err:
            raise ValueError(f"{name}: cannot be read as real numbers ({err})") from err
    if x.dtype == torch.bool or x.is_complex():
        raise ValueError(f"{name}: expected real numbers, got dtype {x.dtype}")
    return x


class Skill(nn.Module):
    """Feature names, selected features, their weights and the DMP constants.

    Buffers: ``weights`` (M, D, K+1) raw-scale shape parameters per feature, ``bias`` (D, K+1)
    the constant feature's, ``selected`` (D, M) bool.
    """

    # class-level annotations, so that TorchScript types these attributes
    constants: DMPConstants
    feature_names: list[str]
    components: list[str]
    num_steps: int

    def __init__(self, feature_names: list[str], components: list[str], weights: Tensor,
                 bias: Tensor, selected: Tensor, constants: DMPConstants | None = None,
                 num_steps: int = 100, metadata: dict | None = None):
        super().__init__()
        constants = DMPConstants() if constants is None else check_constants(
            DMPConstants(*constants))
        feature_names = _names(feature_names, "feature_names")
        components = _names(components, "components")
        weights = torch.as_tensor(weights, dtype=torch.float64)
        bias = torch.as_tensor(bias, dtype=torch.float64)
        selected = torch.as_tensor(selected)
        if selected.dtype != torch.bool and not bool(((selected == 0) | (selected == 1)).all()):
            raise ValueError("selected must be bool (or 0/1)")
        selected = selected.to(torch.bool)
        m, d = len(feature_names), len(components)
        k1 = constants.n_basis + 1
        if tuple(weights.shape) != (m, d, k1):
            raise ValueError(f"weights must have shape (M, D, K+1) = {(m, d, k1)}, got "
                             f"{tuple(weights.shape)}")
        if tuple(bias.shape) != (d, k1):
            raise ValueError(f"bias must have shape (D, K+1) = {(d, k1)}, got "
                             f"{tuple(bias.shape)}")
        if tuple(selected.shape) != (d, m):
            raise ValueError(f"selected must have shape (D, M) = {(d, m)}, got "
                             f"{tuple(selected.shape)}")
        if not (torch.isfinite(weights).all() and torch.isfinite(bias).all()):
            raise ValueError("weights and bias must be finite")
        if not _is_int(num_steps) or num_steps < 2:
            raise ValueError(f"num_steps must be an integer >= 2, got {num_steps!r}")
        if metadata is not None and not isinstance(metadata, dict):
            raise ValueError(f"metadata must be a dict, got {type(metadata).__name__}")
        self.feature_names = list(feature_names)
        self.components = list(components)
        self.constants = constants
        self.num_steps = int(num_steps)
        self.metadata = dict(metadata or {})
        # buffers of their own, contiguous: a view (a permuted selection's weights, one skill's
        # slice of a batch) made torch.export.save warn "No complete tensor found in the group"
        own = {"memory_format": torch.contiguous_format}
        self.register_buffer("weights", (weights * selected.T[..., None]).contiguous())
        self.register_buffer("bias", bias.clone(**own))
        self.register_buffer("selected", selected.clone(**own))

    @classmethod
    def from_selection(cls, feature_names, components, selection, **kwargs) -> "Skill":
        """A skill from a :class:`~skillprior.ssvs.FeatureSelection` batched over components
        (weights (D, M, K+1), intercept (D, K+1), selected (D, M))."""
        return cls(feature_names, components, selection.weights.permute(1, 0, 2),
                   selection.intercept, selection.selected, **kwargs)

    def shape_parameters(self, features: Tensor) -> Tensor:
        """Effective shape parameters (..., D, K+1) for raw features (..., M).

        ``v_d = b_d + Σ_j [j selected for d] φ_j w_dj``: a feature not selected for component d
        does not enter v_d at all, so a NaN there stays out (0 · NaN would be NaN).
        """
        if not torch.jit.is_scripting():
            features = self._check_features(features)
        x = features.to(self.weights.dtype).unsqueeze(-1).unsqueeze(-1)  # (..., M, 1, 1)
        terms = x * self.weights  # (..., M, D, K+1)
        used = self.selected.T.unsqueeze(-1)  # (M, D, 1)
        terms = torch.where(used, terms, torch.zeros_like(terms))
        return terms.sum(-3) + self.bias

    @torch.jit.unused
    def _check_features(self, features) -> Tensor:
        """Eager only: features as a real tensor (..., M), finite wherever the skill uses them."""
        features = _real_tensor(features, "features")
        m = len(self.feature_names)
        if features.dim() < 1 or features.shape[-1] != m:
            raise ValueError(f"features: last dim must be the skill's M = {m} features "
                             f"(feature_names), got shape {tuple(features.shape)}")
        if not torch.compiler.is_compiling():
            bad = (~torch.isfinite(features)).reshape(-1, m).any(0) & self.selected.any(0)
            if bool(bad.any()):
                idx = torch.nonzero(bad).flatten().tolist()
                names = [self.feature_names[j] for j in idx[:5]]
                raise ValueError(f"features: NaN or infinite values in {len(idx)} feature(s) "
                                 f"that the skill uses: {names}{' ...' if len(idx) > 5 else ''} "
                                 f"(indices {idx[:5]})")
        return features

    def forward(self, features: Tensor) -> Tensor:
        """Goal offset (..., D): where the movement comes to rest, relative to y0."""
        return self.shape_parameters(features)[..., 0]

    @torch.jit.export
    def rollout(self, features: Tensor, y0: Tensor, duration: Tensor) -> tuple[Tensor, Tensor]:
        """Trajectory for features (..., M) from y0 (..., D) over ``duration`` (...,) seconds:
        times (..., T) and positions (..., T, D), T = ``num_steps``. Eagerly, ``y0`` and
        ``duration`` may be arrays or numbers."""
        if not torch.jit.is_scripting():
            y0 = _real_tensor(y0, "y0")
            duration = _real_tensor(duration, "duration")
        t, y, _ = rollout(self.shape_parameters(features), y0.to(self.weights.dtype),
                          duration.to(self.weights.dtype), self.num_steps, self.constants)
        return t, y

    def selected_features(self) -> dict[str, list[str]]:
        """Per component, the names of the selected features."""
        return {c: [n for n, s in zip(self.feature_names, self.selected[d].tolist(), strict=True)
                    if s] for d, c in enumerate(self.components)}

    def save(self, path) -> Path:
        """Write the skill to ``path`` atomically (temporary file, then rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "format": FORMAT,
            "feature_names": self.feature_names,
            "components": self.components,
            "constants": self.constants._asdict(),
            "num_steps": self.num_steps,
            "metadata": self.metadata,
            "weights": self.weights,
            "bias": self.bias,
            "selected": self.selected,
        }
        return _write_atomically(path, lambda f: torch.save(payload, f))


def _write_atomically(path: Path, write) -> Path:
    """``write(file)`` into a temporary file beside ``path``, then rename it to ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_skill(path) -> Skill:
    """Restore a skill written by :meth:`Skill.save`; ``ValueError`` names what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no skill file at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise ValueError(f"{path} is not a readable skill file: {err}") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{path} is not a skill file (expected format {FORMAT!r})")
    missing = [k for k in _KEYS if k not in payload]
    if missing:
        raise ValueError(f"{path}: the skill file lacks the keys {missing}")
    try:
        if not isinstance(payload["constants"], dict):
            raise ValueError("constants must be a dict of DMPConstants fields")
        unknown = sorted(set(payload["constants"]) - set(DMPConstants._fields))
        if unknown:
            raise ValueError(f"constants has unknown fields {unknown}")
        return Skill(payload["feature_names"], payload["components"], payload["weights"],
                     payload["bias"], payload["selected"],
                     DMPConstants(**payload["constants"]), payload["num_steps"],
                     payload["metadata"])
    except (TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{path}: not a valid skill file: {err}") from err
