"""Learned skills: the torch module (:mod:`.module`), what executing one needs (:mod:`.plan`),
its export for a controller (:mod:`.export`) and policy search over its weights
(:mod:`.policy_search`)."""

from skillprior.skill.module import Skill, load_skill

__all__ = ["Skill", "load_skill"]
