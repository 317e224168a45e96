"""Perception from calibrated RGB-D cameras: part-labelled clouds without ground-truth labels.

- :mod:`.frames`: the frames (colour, depth, intrinsics, pose) and their folder format;
- :mod:`.scene`: the table removed, the objects separated and named;
- :mod:`.by_models`: parts labelled by fitting the category's models, no prompts;
- :mod:`.prompts`: parts labelled from a few pixel prompts on one image (segmented by
  :mod:`.grow`'s built-in random walker or :mod:`.sam`'s Segment Anything, ``[sam]`` extra),
  carried to the other views through the calibrated cameras;
- :mod:`.perceive`: all of it for one scene, and its score against true labels.
"""

from partwarp.perception.frames import Frame, FramesError, load_frames, save_frames
from partwarp.perception.grow import RegionGrowing
from partwarp.perception.perceive import PerceivedObject, Perception, Score, perceive, score
from partwarp.perception.prompts import Prompts, PromptSegmenter, load_prompts, save_prompts

__all__ = ["Frame", "FramesError", "PerceivedObject", "Perception", "PromptSegmenter", "Prompts",
           "RegionGrowing", "Score", "load_frames", "load_prompts", "perceive", "save_frames",
           "save_prompts", "score"]
