"""Segment Anything (SAM) as a :class:`~partwarp.perception.prompts.PromptSegmenter`.

Needs the optional extra (``pip install 'partwarp[sam]'``: segment-anything, torch) and a
checkpoint the user downloaded (partwarp ships no weights and downloads none). Per part, SAM
is asked with that part's prompts as positives and the other parts' as negatives; of its three
candidate masks the one it scores best is kept; where parts' masks overlap the higher logit
wins; the clicks themselves keep the part they were given for; all is cut to the object's
region.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from partwarp.perception.frames import Frame

MODEL_TYPES = ("vit_h", "vit_l", "vit_b")
INSTALL = "pip install 'partwarp[sam]'"


def _segment_anything() -> Any:
    try:
        import segment_anything
    except ImportError as exc:
        raise ImportError(f"the SAM segmenter needs segment-anything and torch: {INSTALL}") \
            from exc
    return segment_anything


class SamSegmenter:
    """SAM's predictor on a model built from ``checkpoint`` (a ``.pth`` file of
    ``model_type`` "vit_h", "vit_l" or "vit_b"), or on a given model (:meth:`from_model`)."""

    def __init__(self, checkpoint: str | Path, model_type: str = "vit_b", *,
                 device: str = "cpu") -> None:
        if model_type not in MODEL_TYPES:
            raise ValueError(f"SAM model_type must be one of {MODEL_TYPES}, got {model_type!r}")
        checkpoint = Path(checkpoint)
        if not checkpoint.is_file():
            raise FileNotFoundError(f"{checkpoint}: no SAM checkpoint there (partwarp ships no "
                                    "weights: download one from the segment-anything project)")
        sam = _segment_anything()
        model = sam.sam_model_registry[model_type](checkpoint=str(checkpoint))
        self._predictor = sam.SamPredictor(model.to(device))

    @classmethod
    def from_model(cls, model: Any) -> SamSegmenter:
        """A segmenter on ``model``, a ``segment_anything.modeling.Sam`` (e.g. built by
        the package's constructors, without weights, for tests)."""
        segmenter = cls.__new__(cls)
        segmenter._predictor = _segment_anything().SamPredictor(model)
        return segmenter

    def segment(self, frame: Frame, prompts: Mapping[str, np.ndarray],
                region: np.ndarray) -> dict[str, np.ndarray]:
        """part -> (H, W) bool mask: disjoint, inside ``region``; each part's prompts are its
        positives, the other parts' its negatives."""
        region = np.asarray(region, dtype=bool)
        pixels = {p: np.asarray(px, dtype=np.int64).reshape(-1, 2) for p, px in prompts.items()}
        masks = {p: np.zeros(region.shape, dtype=bool) for p in pixels}
        if not pixels:
            return masks
        self._predictor.set_image(frame.color)
        logits = np.stack([self._logits(pixels, part) for part in pixels])
        best = logits.argmax(axis=0)
        above = logits.max(axis=0) > self._predictor.model.mask_threshold
        for i, part in enumerate(pixels):
            masks[part] = region & above & (best == i)
        for part, own in pixels.items():  # a click says what the pixel is
            u, v = own[:, 0], own[:, 1]
            for mask in masks.values():
                mask[v, u] = False
            masks[part][v, u] = region[v, u]
        return masks

    def _logits(self, pixels: Mapping[str, np.ndarray], part: str) -> np.ndarray:
        """(H, W) logits of SAM's best-scored mask for ``part``."""
        others = [px for p, px in pixels.items() if p != part]
        coords = np.concatenate([pixels[part], *others]).astype(np.float64)
        labels = np.concatenate([np.ones(len(pixels[part])),
                                 np.zeros(sum(len(px) for px in others))])
        logits, scores, _ = self._predictor.predict(point_coords=coords, point_labels=labels,
                                                    multimask_output=True, return_logits=True)
        return np.asarray(logits[int(np.argmax(scores))], dtype=np.float64)
