"""Learned skills: the torch module (:mod:`.module`), what executing one needs (:mod:`.plan`),
and policy search over its weights (:mod:`.policy_search`)."""

from skillprior.skill.module import PROGRAM_FORMAT, PROGRAM_INFO, Skill, load_skill

__all__ = ["PROGRAM_FORMAT", "PROGRAM_INFO", "Skill", "load_skill"]
