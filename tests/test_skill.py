"""The learned skill module: outputs, persistence, TorchScript/export, bad input."""

import numpy as np
import pytest
import torch

import skillprior
from skillprior.dmp import DMPConstants, rollout
from skillprior.skill import Skill


def make_skill(seed=0, m=6, d=3):
    g = torch.Generator().manual_seed(seed)
    k1 = DMPConstants().n_basis + 1
    selected = torch.rand(d, m, generator=g) < 0.4
    weights = torch.randn(m, d, k1, generator=g, dtype=torch.float64)
    bias = torch.randn(d, k1, generator=g, dtype=torch.float64)
    names = [f"pos_o1_p{j}_x" for j in range(m)]
    return Skill(names, ["x", "y", "z"][:d], weights, bias, selected, num_steps=60,
                 metadata={"task": "test"})



def _valid_kwargs() -> dict:
    """Fresh arguments of a valid Skill (M = 6 features, x/y/z, K + 1 = 5): the base that the
    bad-construction tests spoil one argument of."""
    return dict(feature_names=[f"f{j}" for j in range(6)], components=["x", "y", "z"],
                weights=torch.zeros(6, 3, 5), bias=torch.zeros(3, 5),
                selected=torch.zeros(3, 6, dtype=torch.bool))

def test_goal_offset_is_bias_plus_selected_weights():
    skill = make_skill()
    phi = torch.randn(4, 6, dtype=torch.float64)
    expected = skill.bias[:, 0] + torch.einsum(
        "bm,dm,md->bd", phi, skill.selected.double(), skill.weights[:, :, 0])
    torch.testing.assert_close(skill(phi), expected)
    # unselected features do not matter
    phi2 = phi.clone()
    j = int((~skill.selected[0]).nonzero()[0])
    if not skill.selected[:, j].any():
        phi2[:, j] += 10.0
        torch.testing.assert_close(skill(phi2), skill(phi))


def test_rollout_comes_to_rest_at_y0_plus_offset():
    skill = make_skill(1)
    phi = torch.randn(2, 6, dtype=torch.float64)
    y0 = torch.randn(2, 3, dtype=torch.float64)
    t, y = skill.rollout(phi, y0, torch.tensor([1.5, 2.0], dtype=torch.float64))
    assert t.shape == (2, 60) and y.shape == (2, 60, 3)
    torch.testing.assert_close(y[:, 0], y0)
    _, y_long, _ = rollout(skill.shape_parameters(phi), y0, torch.tensor(2.0), 400,
                           skill.constants, horizon=4.0)
    torch.testing.assert_close(y_long[:, -1], y0 + skill(phi), atol=1e-4, rtol=0)


def test_save_load_round_trip(tmp_path):
    skill = make_skill(2)
    path = skill.save(tmp_path / "sub" / "skill.pt")
    loaded = skillprior.load_skill(path)
    assert loaded.feature_names == skill.feature_names
    assert loaded.metadata == {"task": "test"}
    assert loaded.selected_features() == skill.selected_features()
    phi = torch.randn(3, 6, dtype=torch.float64)
    y0 = torch.zeros(3, 3, dtype=torch.float64)
    dur = torch.ones(3, dtype=torch.float64)
    torch.testing.assert_close(loaded.rollout(phi, y0, dur), skill.rollout(phi, y0, dur),
                               rtol=0, atol=0)
    assert not list(tmp_path.glob("sub/.*.tmp"))


def test_load_rejects_foreign_and_missing_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no skill file"):
        skillprior.load_skill(tmp_path / "nope.pt")
    torch.save({"hello": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a skill file"):
        skillprior.load_skill(tmp_path / "other.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="not a readable skill file"):
        skillprior.load_skill(tmp_path / "junk.pt")


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_torchscript_and_export_give_the_same_outputs():
    skill = make_skill(3)
    phi = torch.randn(5, 6, dtype=torch.float64)
    y0 = torch.randn(5, 3, dtype=torch.float64)
    dur = torch.full((5,), 1.2, dtype=torch.float64)
    scripted = torch.jit.script(skill)
    torch.testing.assert_close(scripted(phi), skill(phi), rtol=0, atol=0)
    torch.testing.assert_close(scripted.rollout(phi, y0, dur), skill.rollout(phi, y0, dur),
                               rtol=0, atol=1e-12)
    exported = torch.export.export(skill, (phi,))
    torch.testing.assert_close(exported.module()(phi), skill(phi), rtol=0, atol=1e-12)

    class Rollout(torch.nn.Module):
        def __init__(self, s):
            super().__init__()
            self.s = s

        def forward(self, phi, y0, dur):
            return self.s.rollout(phi, y0, dur)

    ex_roll = torch.export.export(Rollout(skill), (phi, y0, dur))
    torch.testing.assert_close(ex_roll.module()(phi, y0, dur), skill.rollout(phi, y0, dur),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"weights": torch.zeros(5, 3, 5)}, "weights must have shape"),
        ({"bias": torch.zeros(3, 4)}, "bias must have shape"),
        ({"selected": torch.zeros(6, 3, dtype=torch.bool)}, "selected must have shape"),
        ({"feature_names": ["a"] * 6}, "unique"),
        ({"weights": torch.full((6, 3, 5), float("nan"))}, "finite"),
    ],
)
def test_bad_construction_is_rejected(kwargs, match):
    base = _valid_kwargs()
    with pytest.raises(ValueError, match=match):
        Skill(**{**base, **kwargs})


# --- bad input (issue 13) ------------------------------------------------------------------


def _skill_with_unused_feature():
    """A skill whose feature 5 no component uses, and feature 0 only x uses."""
    k1 = DMPConstants().n_basis + 1
    g = torch.Generator().manual_seed(7)
    selected = torch.zeros(3, 6, dtype=torch.bool)
    selected[0, 0] = True
    selected[:, 1:5] = True
    names = [f"f{j}" for j in range(6)]
    return Skill(names, ["x", "y", "z"], torch.randn(6, 3, k1, generator=g, dtype=torch.float64),
                 torch.randn(3, k1, generator=g, dtype=torch.float64), selected, num_steps=30)


def test_nan_in_a_feature_the_skill_does_not_use_is_ignored():
    skill = _skill_with_unused_feature()
    phi = torch.randn(4, 6, dtype=torch.float64)
    nan = phi.clone()
    nan[:, 5] = float("nan")  # used by no component
    torch.testing.assert_close(skill(nan), skill(phi), rtol=0, atol=0)
    y0 = torch.zeros(4, 3, dtype=torch.float64)
    dur = torch.ones(4, dtype=torch.float64)
    torch.testing.assert_close(skill.rollout(nan, y0, dur), skill.rollout(phi, y0, dur),
                               rtol=0, atol=0)
    # the exported and the scripted graphs mask it too (no eager check there)
    ep = torch.export.export(skill, (phi,)).module()
    torch.testing.assert_close(ep(nan), skill(phi), rtol=0, atol=0)
    with pytest.warns(DeprecationWarning):
        scripted = torch.jit.script(skill)
    torch.testing.assert_close(scripted(nan), skill(phi), rtol=0, atol=0)


def test_nan_in_a_used_feature_is_an_error_naming_it():
    skill = _skill_with_unused_feature()
    phi = torch.randn(2, 6, dtype=torch.float64)
    phi[1, 0] = float("inf")  # used by x only: y and z would stay finite, x would not
    with pytest.raises(ValueError, match=r"^features: NaN or infinite .* \['f0'\]"):
        skill(phi)
    with pytest.raises(ValueError, match=r"^features:"):
        skill.rollout(phi, torch.zeros(2, 3), torch.ones(2))
    with pytest.raises(ValueError, match=r"^features: last dim must be the skill's M = 6"):
        skill(torch.zeros(5, dtype=torch.float64))


def test_arrays_and_numbers_are_accepted_eagerly():
    skill = _skill_with_unused_feature()
    phi = torch.randn(6, dtype=torch.float64)
    torch.testing.assert_close(skill(phi.numpy()), skill(phi), rtol=0, atol=0)
    torch.testing.assert_close(skill(phi.tolist()), skill(phi), rtol=0, atol=0)
    y0 = torch.randn(3, dtype=torch.float64)
    ref = skill.rollout(phi, y0, torch.tensor(2.0, dtype=torch.float64))
    for args in ((phi, y0, 2.0), (phi.numpy(), y0.numpy(), np.float64(2.0)), (phi, y0, 2)):
        torch.testing.assert_close(skill.rollout(*args), ref, rtol=0, atol=0)
    with pytest.raises(ValueError, match=r"^features: cannot be read"):
        skill("abc")
    with pytest.raises(ValueError, match=r"^duration: cannot be read"):
        skill.rollout(phi, y0, "2 s")
    with pytest.raises(ValueError, match=r"^y0: expected real numbers"):
        skill.rollout(phi, torch.zeros(3, dtype=torch.bool), 1.0)


def _payload(skill):
    return {"format": "skillprior.skill/1", "feature_names": skill.feature_names,
            "components": skill.components, "constants": skill.constants._asdict(),
            "num_steps": skill.num_steps, "metadata": {}, "weights": skill.weights,
            "bias": skill.bias, "selected": skill.selected}


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda p: p.pop("weights"), r"lacks the keys \['weights'\]"),
        (lambda p: (p.pop("constants"), p.pop("num_steps")),
         r"lacks the keys \['constants', 'num_steps'\]"),
        (lambda p: p.update(constants={"n_basis": 4, "alpha": 1.0}), "unknown fields"),
        (lambda p: p.update(constants={"n_basis": 0}), "constants.n_basis"),
        (lambda p: p.update(num_steps=2.5), "num_steps must be an integer"),
        (lambda p: p.update(bias=torch.zeros(2, 5)), "bias must have shape"),
        (lambda p: p.update(feature_names="abc"), "feature_names: expected a list"),
    ],
)
def test_load_names_what_a_damaged_skill_file_lacks(tmp_path, edit, match):
    payload = _payload(make_skill(4))
    edit(payload)
    torch.save(payload, tmp_path / "skill.pt")
    with pytest.raises(ValueError, match=match):
        skillprior.load_skill(tmp_path / "skill.pt")
    # the unedited payload loads (the cases above fail for their edit alone)
    torch.save(_payload(make_skill(4)), tmp_path / "good.pt")
    assert skillprior.load_skill(tmp_path / "good.pt").num_steps == 60


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_steps": 10.0}, "num_steps must be an integer"),
        ({"num_steps": True}, "num_steps must be an integer"),
        ({"components": ["x", "x", "z"]}, "components must be unique"),
        ({"selected": torch.full((3, 6), 2)}, "selected must be bool"),
        ({"metadata": ["task"]}, "metadata must be a dict"),
        ({"constants": DMPConstants(alpha_z=-1.0)}, "constants.alpha_z"),
    ],
)
def test_more_bad_construction_is_rejected(kwargs, match):
    base = _valid_kwargs()
    with pytest.raises(ValueError, match=match):
        Skill(**{**base, **kwargs})
    assert Skill(**base).num_steps == 100
