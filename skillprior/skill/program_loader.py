"""Load a ``skill.pt2`` and check its weights: torch and the standard library only.

This module is shipped beside every exported skill as ``load_skill.py``
(:func:`skillprior.skill.export.export_skill`), so that a controller without skillprior
can verify the program before it runs it::

    from load_skill import load_skill
    program, info = load_skill("skill.pt2")      # ValueError if a weight was changed
    goal_offset, t, y = program(features, y0, duration)

The weights' digest (``info["weights_sha256"]``) is SHA-256 over the program's tensors (its
``state_dict`` and ``constants``) in sorted name order; per tensor it hashes the name (UTF-8),
a NUL byte, the dtype's name (e.g. ``float64``), a NUL byte, the shape as comma-separated
integers, a NUL byte and the tensor's bytes (contiguous, native byte order). ``tensors`` holds
the same digest of each tensor alone, so that a mismatch names the changed tensor.
"""

import hashlib
import json

import torch

INFO_FILE = "skill.json"


def _tensor_bytes(t):
    t = t.detach().cpu().contiguous()
    return t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b""


def _update(h, name, t):
    h.update(name.encode("utf-8") + b"\0" + str(t.dtype).removeprefix("torch.").encode()
             + b"\0" + ",".join(str(n) for n in t.shape).encode() + b"\0")
    h.update(_tensor_bytes(t))


def program_tensors(program):
    """The named tensors of an ``ExportedProgram``: its state_dict and constants, by name."""
    tensors = {**program.state_dict, **{k: v for k, v in program.constants.items()
                                        if isinstance(v, torch.Tensor)}}
    return dict(sorted(tensors.items()))


def weights_digest(program):
    """``{"algorithm", "total", "tensors": {name: hex}}`` of an ``ExportedProgram``'s tensors."""
    tensors = program_tensors(program)
    total = hashlib.sha256()
    each = {}
    for name, t in tensors.items():
        _update(total, name, t)
        one = hashlib.sha256()
        _update(one, name, t)
        each[name] = one.hexdigest()
    return {"algorithm": "sha256 over (name, dtype, shape, bytes) of the state_dict and "
                         "constants tensors in sorted name order",
            "total": total.hexdigest(), "tensors": each}


def load_skill(path, verify=True):
    """``(program, info)``: the callable ``program(features (B, M), y0 (B, D), duration (B,))``
    → ``(goal_offset (B, D), t (B, T), y (B, T, D))`` and the parsed ``skill.json``.

    With ``verify`` (default), ValueError when the weights' SHA-256 is not the one the export
    recorded, naming the tensors that differ.
    """
    extra = {INFO_FILE: ""}
    program = torch.export.load(str(path), extra_files=extra)
    if not extra[INFO_FILE]:
        raise ValueError(f"{path}: no {INFO_FILE} inside; not an exported skill")
    info = json.loads(extra[INFO_FILE])
    if verify:
        want = info.get("weights_sha256")
        if not isinstance(want, dict) or "total" not in want:
            raise ValueError(f"{path}: {INFO_FILE} records no weights_sha256")
        got = weights_digest(program)
        if got["total"] != want["total"]:
            names = sorted(set(got["tensors"]) | set(want.get("tensors", {})))
            bad = [n for n in names if got["tensors"].get(n) != want.get("tensors", {}).get(n)]
            raise ValueError(f"{path}: the weights' SHA-256 {got['total']} is not the recorded "
                             f"{want['total']}; changed tensors: {bad}")
    return program.module(), info
