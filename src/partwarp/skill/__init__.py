"""One-shot skill transfer: demonstrations, interaction points, relation selection, final pose."""

from partwarp.skill.demonstration import Demonstration, DemonstrationFileError, load_rndf
from partwarp.skill.interaction import DELTA_M, K_ANCHORS, MAX_POINTS, InteractionPoints
from partwarp.skill.learn import learn_skill
from partwarp.skill.learned import Skill, SkillFileError
from partwarp.skill.method import METHODS, Method
from partwarp.skill.part_map import PartMap
from partwarp.skill.placement import CONFIDENCE_SCALE_M
from partwarp.skill.retarget import retarget
from partwarp.skill.transfer import Transfer, transfer

__all__ = ["CONFIDENCE_SCALE_M", "DELTA_M", "K_ANCHORS", "MAX_POINTS", "METHODS",
           "Demonstration", "DemonstrationFileError", "InteractionPoints", "Method",
           "PartMap", "Skill", "SkillFileError", "Transfer", "learn_skill", "load_rndf", "retarget",
           "transfer"]
