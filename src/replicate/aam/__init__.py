"""Active appearance models: the model, the fitter (one image) and the tracker (a video)."""

from .fitter import AAMFitter, FitResult
from .build import build_from_annotations
from .model import AAM, TrainingFrames
from .tracker import AAMTracker, TrackResult
from .warp import ReferenceFrame, to_grey

__all__ = ["build_from_annotations", "AAM", "AAMFitter", "AAMTracker", "FitResult", "ReferenceFrame", "TrackResult", "TrainingFrames", "to_grey"]
