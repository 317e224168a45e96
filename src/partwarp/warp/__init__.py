"""Shape warping: CPD registration, per-part shape models (CPD + PCA) and fitting them to clouds."""

from partwarp.warp.fit import Fit, fit_shape, label_groups
from partwarp.warp.model import (
    FORMAT_VERSION,
    ModelFileError,
    ShapeModel,
    train_shape_model,
)
from partwarp.warp.options import FitOptions

__all__ = ["FORMAT_VERSION", "Fit", "FitOptions", "ModelFileError", "ShapeModel", "fit_shape",
           "label_groups", "train_shape_model"]
