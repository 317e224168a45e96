"""Perception from calibrated RGB-D cameras: part-labelled clouds without ground-truth labels.

- :mod:`.frames`: the frames (colour, depth, intrinsics, pose) and their folder format;
- :mod:`.scene`: the table removed, the objects separated and named;
- :mod:`.by_models`: parts labelled by fitting the category's models, no prompts;
- :mod:`.prompts`: parts labelled from a few pixel prompts on one image, carried to the other
  views through the calibrated cameras.
"""

from partwarp.perception.frames import Frame, FramesError, load_frames, save_frames

SEGMENTATIONS = ("truth", "models", "prompts")
"""Where a benchmark's part labels come from: the simulator's (``truth``), or perceived from
the RGB-D frames by the category's models or by prompts on one image."""

__all__ = ["SEGMENTATIONS", "Frame", "FramesError", "load_frames", "save_frames"]
