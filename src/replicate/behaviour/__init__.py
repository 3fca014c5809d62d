"""The behaviour model: segmentation, sub-trajectories, their clustering into groups, group models (paper section 3)."""

from .segmentation import Segmentation, find_nodes, mean_shift_modes, segment
from .subtrajectory import SubTrajectories, extract_subtrajectories, piece_to_frames, resample_piece
from .clustering import GroupingResult, group_subtrajectories
from .groups import GroupModel, split_vector
from .vlmm import VLMM
from .model import BehaviourModel

__all__ = ["Segmentation", "find_nodes", "mean_shift_modes", "segment", "SubTrajectories",
           "extract_subtrajectories", "piece_to_frames", "resample_piece", "GroupingResult",
           "group_subtrajectories", "GroupModel", "split_vector", "VLMM", "BehaviourModel"]
