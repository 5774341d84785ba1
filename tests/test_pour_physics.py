"""The pour's hollow bottle and particles (skillprior.sim.execute.physx_arm.shell_profile /
narrowest_passage, skillprior.sim.execute.physx_world.particle_contact_offset): the wall's thickness
normal to the profile, the mouth's passage against a closed form, and contact offsets that
cover a falling particle's step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skillprior.sim.execute.physx_arm import PhysicsConfig, narrowest_passage, shell_profile
from skillprior.sim.execute.physx_world import MAX_FALL, SHELL_THICKNESS, particle_contact_offset
from skillprior.sim.world.objects import make_object

BOTTLES = {  # the pour's object sets (sim/tasks/pour.py): default, large, small bottle
    "bottle": {},
    "large bottle": {"diameter": 0.075, "height": 0.24, "neck_diameter": 0.030},
    "small bottle": {"diameter": 0.055, "height": 0.17, "neck_diameter": 0.025},
}


@pytest.mark.parametrize("name", list(BOTTLES))
def test_shell_wall_is_its_thickness_normal_to_every_band(name):
    mesh = make_object("bottle", **BOTTLES[name]).mesh
    heights, outer, inner = shell_profile(mesh, SHELL_THICKNESS)
    for i in range(len(heights) - 1):
        a = np.array([outer[i], heights[i]])
        b = np.array([outer[i + 1], heights[i + 1]])
        t = (b - a) / np.linalg.norm(b - a)
        normal = np.array([-t[1], t[0]])  # inward (towards the axis on a vertical wall)
        for end, p in enumerate((a, b)):
            q = inner[i, end]
            if q[0] <= 0.5 * p[0] + 1e-12:  # clamped at half the radius (never for a bottle)
                continue
            assert np.dot(q - p, normal) == pytest.approx(SHELL_THICKNESS, abs=1e-9)
            assert np.dot(q - p, t) == pytest.approx(0.0, abs=1e-9)
    # the sloping shoulder's wall is 3 mm thick, not 3 mm radially (which left < 1 mm)
    shoulder = int(np.argmax(np.abs(np.diff(outer)) / np.diff(heights)))
    assert outer[shoulder] - inner[shoulder, 0, 0] < SHELL_THICKNESS


@pytest.mark.parametrize("name", list(BOTTLES))
def test_narrowest_passage_is_the_mouths_inner_diameter(name):
    kw = {"neck_diameter": 0.028, **BOTTLES[name]}
    rn = kw["neck_diameter"] / 2
    # the catalogue's mouth band: (rn, h - 2 mm) -> (rn - 1 mm, h); its wall's inner edge at
    # the top lies SHELL_THICKNESS along the band's normal, the sector chord's flat cos(pi/16)
    dr, dz = -0.001, 0.002
    top = rn - 0.001 - SHELL_THICKNESS * dz / math.hypot(dr, dz)
    expected = 2 * top * math.cos(math.pi / 16)
    got = narrowest_passage(make_object("bottle", **BOTTLES[name]).mesh, SHELL_THICKNESS)
    assert got == pytest.approx(expected, rel=1e-6)
    assert got < kw["neck_diameter"] - 2 * SHELL_THICKNESS  # narrower than the neck's bore


def test_contact_offset_covers_a_falling_grains_step():
    for hz in (250.0, 500.0, 1000.0):
        c = PhysicsConfig(physics_hz=hz, control_hz=50.0)
        step = math.sqrt(2 * 9.81 * MAX_FALL) / hz  # m moved in one physics step
        assert 2 * particle_contact_offset(c) == pytest.approx(step)
    assert particle_contact_offset(PhysicsConfig()) < 0.01  # below the scene's 1 cm default
