"""One-shot skill transfer: demonstrations, interaction points, relation selection, final pose."""

from partwarp.skill.demonstration import Demonstration, DemonstrationFileError, load_rndf
from partwarp.skill.interaction import DELTA_M, K_ANCHORS, MAX_POINTS, InteractionPoints
from partwarp.skill.placement import CONFIDENCE_SCALE_M, pose_distance
from partwarp.skill.transfer import (
    METHODS,
    Method,
    Observation,
    Skill,
    SkillFileError,
    Transfer,
    learn_skill,
    transfer,
)

__all__ = ["CONFIDENCE_SCALE_M", "DELTA_M", "K_ANCHORS", "MAX_POINTS", "METHODS",
           "Demonstration", "DemonstrationFileError", "InteractionPoints", "Method",
           "Observation", "Skill", "SkillFileError", "Transfer", "learn_skill", "load_rndf",
           "pose_distance", "transfer"]
