"""The SAM adapter on a tiny, randomly initialised SAM built by segment_anything's own
constructors (no weights exist to ship): its masks have the promised shape, are disjoint,
stay inside the object's region and keep every click on its part."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

from partwarp.perception.frames import Frame

torch = pytest.importorskip("torch", reason="the SAM extra is not installed "
                            "(pip install 'partwarp[sam]')")
modeling = pytest.importorskip("segment_anything.modeling", reason="the SAM extra is not "
                               "installed (pip install 'partwarp[sam]')")

from partwarp.perception.sam import SamSegmenter  # noqa: E402

IMAGE, PATCH, DIM = 64, 16, 32


def tiny_sam():
    torch.manual_seed(0)
    grid = IMAGE // PATCH
    return modeling.Sam(
        image_encoder=modeling.ImageEncoderViT(
            img_size=IMAGE, patch_size=PATCH, embed_dim=DIM, depth=1, num_heads=2,
            out_chans=DIM, norm_layer=partial(torch.nn.LayerNorm, eps=1e-6)),
        prompt_encoder=modeling.PromptEncoder(
            embed_dim=DIM, image_embedding_size=(grid, grid), input_image_size=(IMAGE, IMAGE),
            mask_in_chans=4),
        mask_decoder=modeling.MaskDecoder(
            num_multimask_outputs=3, transformer_dim=DIM, iou_head_depth=1,
            iou_head_hidden_dim=16,
            transformer=modeling.TwoWayTransformer(depth=1, embedding_dim=DIM, mlp_dim=64,
                                                   num_heads=2)),
        pixel_mean=[123.675, 116.28, 103.53], pixel_std=[58.395, 57.12, 57.375]).eval()


def test_the_sam_adapter_gives_disjoint_masks_inside_the_region_that_keep_the_clicks():
    h, w = 48, 80
    rng = np.random.default_rng(0)
    frame = Frame(rng.integers(0, 256, (h, w, 3), dtype=np.uint8), np.ones((h, w)),
                  np.array([[60.0, 0, w / 2], [0, 60.0, h / 2], [0, 0, 1]]), np.eye(4))
    region = np.zeros((h, w), dtype=bool)
    region[8:40, 10:70] = True
    prompts = {"cup": np.array([[20, 20], [30, 30], [15, 35]]),
               "handle": np.array([[60, 15], [65, 30]]),
               "lid": np.array([[40, 10], [45, 12]])}
    masks = SamSegmenter.from_model(tiny_sam()).segment(frame, prompts, region)
    assert list(masks) == list(prompts)
    stack = np.stack(list(masks.values()))
    assert stack.shape == (3, h, w) and stack.dtype == bool
    assert stack.sum(axis=0).max() <= 1  # disjoint
    assert not stack[:, ~region].any()  # inside the region
    for part, pixels in prompts.items():
        assert masks[part][pixels[:, 1], pixels[:, 0]].all(), part


def test_a_missing_checkpoint_or_an_unknown_model_type_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="no SAM checkpoint"):
        SamSegmenter(tmp_path / "sam_vit_b.pth")
    with pytest.raises(ValueError, match="model_type must be one of"):
        SamSegmenter(tmp_path / "sam.pth", "vit_x")
