"""The model of facial behaviour: learning (paper sections 3.3-3.5) and generation (section 3.6)."""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from .._checks import RequiresFit, as_trajectory, check_count, check_fitted, check_fps, position_in_sequence, sequence_lengths
from ..errors import InputError
from ..io import read_model, save_model
from ..measures import HIGH_FREQUENCY_BOUNDS, acceleration_power, spread, verdict
from .groups import DENSITIES, GroupModel, split_vector
from .clustering import GroupingResult, group_subtrajectories
from .segmentation import Segmentation, segment
from .subtrajectory import extract_subtrajectories, piece_to_frames
from .validity import check_model
from .vlmm import VLMM

__all__ = ["BehaviourModel", "JUNCTIONS", "PAPER", "default_group_band", "default_n_groups",
           "default_p_min", "default_timing_floor", "step_autocorrelation"]

_KIND = "BehaviourModel"
#: Pieces per group that the data-driven ``K`` aims at (:func:`default_n_groups`).
MEMBERS_PER_GROUP = 5
#: Occurrences a VLMM context needs before it is kept (:func:`default_p_min`).
MIN_CONTEXT_COUNT = 3
#: The timings' spread in the group vectors, relative to the trajectory's spread. The paper's raw
#: seconds (weight 1) come to 0.01-0.04 of the ratio on the AAM parameters of the book's videos;
#: a tenth keeps timings as minor as the paper has them (held-out scores change within the seed
#: spread between 0.05 and 0.25; a timing as heavy as a point, 1, lowers the speed overlap of
#: the recovery test from 0.83 to 0.76) while making the model independent of the units.
TIME_SCALE = 0.1
#: Frames over which a ``"smooth"`` junction turns each piece's velocity into their mean. On V1,
#: whose short pieces meet at speed, the acceleration power above 5 Hz was 1.59, 1.36, 1.23 and
#: 1.19 times the data's at 2, 3, 4 and 6 frames (1.92 with no velocity matching; measured when
#: the new piece alone took the previous one's velocity); longer windows bend the pieces further
#: from their data.
SMOOTH_FRAMES = 4
#: Frequency (Hz) below which the groups model a trajectory whose frame steps are noise
#: (:func:`default_group_band`): the jitter claim's 5 Hz, or a fifth of the frame rate for
#: slower videos.
GROUP_BAND = 5.0
#: Frames generated, and their seed, to check whether groups fitted to every frequency give the
#: data's high frequencies back (:meth:`BehaviourModel.fit`): on 5000, the check's spread over
#: seeds is 0.01-0.12 on the book's trajectories and the noisy known model. Its standard error
#: is taken from :data:`CHECK_BLOCKS` equal blocks of the frames (0.02-0.12 there, of the same
#: order as the spread over seeds).
CHECK_FRAMES = 5000
CHECK_SEED = 0
CHECK_BLOCKS = 5
#: The paper's fixed settings, the raw timings of its sub-trajectory vectors, its Gaussian groups, and
#: generated timings made monotone by their running maximum.
PAPER = {"n_groups": 12, "p_min": 0.01, "epsilon": 0.01, "time_weight": 1.0, "group_density": "gaussian",
         "timing_floor": 0.0}
#: How generated pieces meet (see :meth:`BehaviourModel.sample`).
JUNCTIONS = ("smooth", "early", "linear", "condition", "none")


#: The spreads (RMS distance of the frames to their mean) a trajectory may have: squared, and
#: summed over frames and dimensions, they stay far inside floating point's range.
SCALE_RANGE = (1e-100, 1e100)


def check_scale(Y: np.ndarray) -> None:
    """Refuse a trajectory that does not move, or whose spread is outside :data:`SCALE_RANGE`
    (nothing else depends on the units: the model is the same for ``Y`` scaled by any factor)."""
    X = Y - Y.mean(axis=0)
    top, (low, high) = np.abs(X).max(), SCALE_RANGE
    if top == 0:
        raise InputError("Y is constant: every frame has the same parameters, so there is no behaviour to model")
    s = top * spread(X / top)                  # scaled first, so that squares neither under- nor overflow
    if not low <= s <= high:
        raise InputError(f"Y's spread (RMS distance of its frames to their mean) is {s:.3g}, outside "
                         f"[{low:g}, {high:g}], where floating point fails: rescale Y, e.g. divide it by {s:.3g}")


def default_n_groups(n_pieces: int) -> int:
    """``K`` from the data: about :data:`MEMBERS_PER_GROUP` pieces a group, between 2 and 12.

    With the paper's fixed 12 groups a 317-frame video (about 30 pieces) has mostly one-member
    groups, which can only replay their member; 12 is kept as the ceiling (the paper's value,
    reached from about 100 pieces, some 1000 frames of talking).
    """
    return int(np.clip(n_pieces // MEMBERS_PER_GROUP, min(2, n_pieces), 12))


def default_p_min(n_labels: int) -> float:
    """The VLMM's ``P_min`` (and ``ε``) from the data: a context must have been seen
    :data:`MIN_CONTEXT_COUNT` times, and never less often than the paper's 0.01; at most 1 (a
    probability), which fewer than :data:`MIN_CONTEXT_COUNT` labels reach."""
    return min(1.0, max(0.01, MIN_CONTEXT_COUNT / max(n_labels, 1)))


def default_timing_floor(delta: np.ndarray) -> float:
    """The smallest time step of a generated piece, relative to its mean step, from the data: the
    smallest of the training pieces' own steps relative to theirs (0.07-0.16 on the book's
    videos), so that a piece drawn with its member's timings keeps them.

    A higher floor slows the fastest stretches of every piece: at the 5% quantile of the steps
    (0.24-0.28), pieces drawn with their members' timings kept 0.58 of the real clip
    ``cap12_edit``'s acceleration power above 5 Hz, against 0.72 with no floor.

    Parameters
    ----------
    delta : (n_pieces, n_samples) ndarray
        The training pieces' timings.
    """
    steps = np.diff(delta, axis=1)
    mean = steps.mean(axis=1, keepdims=True)
    ratio = steps / np.where(mean > 0, mean, 1.0)
    # the smallest step reaches 1 only for pieces crossed at a uniform pace; half the mean step is floor enough
    return float(np.clip(ratio.min(), 0.0, 0.5))


def step_autocorrelation(Y: np.ndarray, lengths=None) -> float:
    """The lag-1 autocorrelation of a trajectory's frame steps, pooled over its parameters.

    Motion carries from one frame to the next, so the steps of a moving face are positively
    correlated; white measurement noise makes each step undo the last (-0.5 for noise alone).
    Steps that cross a boundary between the sequences of ``lengths`` are left out.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
    lengths : (n_sequences,) int ndarray, optional

    Returns
    -------
    float
        In [-1, 1]; 0 for fewer than 3 frames in every sequence or steps that are all equal.

    Examples
    --------
    >>> t = np.arange(500) / 25
    >>> round(step_autocorrelation(np.c_[np.sin(t)]), 2)
    1.0
    >>> round(step_autocorrelation(np.random.default_rng(0).standard_normal((5000, 3))), 1)
    -0.5
    """
    Y = np.asarray(Y, float)
    pos = position_in_sequence(sequence_lengths(lengths, len(Y)))
    step = np.diff(Y, axis=0)[pos[1:] >= 1]          # steps inside a sequence
    pairs = np.flatnonzero(pos[2:][pos[1:-1] >= 1] >= 2) if len(Y) > 2 else np.zeros(0, int)
    step = step - step.mean(axis=0) if len(step) else step
    var = float((step * step).sum())
    if var == 0 or not len(pairs):
        return 0.0
    return float((step[pairs + 1] * step[pairs]).sum() / var)


def default_group_band(Y: np.ndarray, fps: float, lengths=None) -> float:
    """The band (Hz) the groups model, from the data: below :data:`GROUP_BAND` (at most a fifth
    of ``fps``) where the trajectory's frame steps are negatively correlated
    (:func:`step_autocorrelation`), so that measurement noise rather than motion sets its
    high frequencies; 0 (every frequency) elsewhere.

    Fitted to noisy frames, a group's kept modes absorb part of the noise, which drawn pieces
    do not give back: on a known model's trajectory plus white noise of 30% of the spread
    (step autocorrelation -0.26) the generated behaviour had 0.48 of the data's power above
    5 Hz. With the groups fitted below 5 Hz, the misfits carry the whole of the detail, and it
    had 0.96; on the dlib landmark trajectories of the real clips (-0.19, -0.23) the held-out
    speed overlap rose from 0.895 to 0.903 and from 0.869 to 0.891. The AAM trajectories of
    the book's videos (+0.12 to +0.68) keep their detail in the groups: fitted below 5 Hz, they
    lost 0.011-0.026 of held-out speed overlap.
    """
    return min(GROUP_BAND, fps / 5) if step_autocorrelation(Y, lengths) < 0 else 0.0


def _low_passed(Y: np.ndarray, fps: float, band: float, lengths: np.ndarray) -> np.ndarray:
    """Each sequence of ``Y`` through a zero-phase second-order Butterworth low-pass at ``band``
    Hz (sequences too short for the filter's padding are left as they are)."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(2, band, fs=fps, output="sos")
    out = Y.copy()
    for a, b in zip(np.r_[0, np.cumsum(lengths)[:-1]], np.cumsum(lengths)):
        if b - a > 3 * (2 * len(sos) + 1):
            out[a:b] = sosfiltfilt(sos, Y[a:b], axis=0)
    return out


def _plain(settings: dict) -> dict:
    """``settings`` with numpy scalars turned into the Python values JSON can hold."""
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in settings.items()}


def _velocity_weights(n: int) -> np.ndarray:
    """``W h₁₀(i / W)`` for the ``n`` frames of a piece, ``W`` = :data:`SMOOTH_FRAMES` (at most half
    the piece): added times ``dv`` from a piece's start, they change its first step by about
    ``dv`` and leave the frames from ``W`` on as they were; see :meth:`BehaviourModel.sample_pieces`."""
    w = min(SMOOTH_FRAMES, (n - 1) / 2)
    v = np.clip(np.arange(n) / w, 0, 1)
    return w * (v ** 3 - 2 * v ** 2 + v)


def _path_fraction(piece: np.ndarray) -> np.ndarray:
    """How far along its path each frame of an ``(n, d)`` piece is: 0 at its first frame, 1 at
    its last (in time, for a piece that does not move)."""
    c = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(piece, axis=0), axis=1))]
    return c / c[-1] if c[-1] > 0 else np.linspace(0.0, 1.0, len(piece))


def _half_fade(t: np.ndarray) -> np.ndarray:
    """``h₀₀(min(1, 2t))``: the cubic Hermite weight that falls from 1 at ``t = 0`` to 0 at
    ``t = 1/2`` with zero slope at both ends, with which a junction's gap (and a residual
    stretch's shift) fades out over the first half of a piece."""
    u = np.clip(2 * t, 0, 1)
    return 2 * u ** 3 - 3 * u ** 2 + 1


def _continued(stretch: np.ndarray, follow: np.ndarray) -> np.ndarray:
    """An ``(m, d)`` stretch of misfits shifted to start at ``follow`` (where the misfits before
    it would have gone on), the shift fading out over its first half (:func:`_half_fade`)."""
    return stretch + _half_fade(np.arange(len(stretch)) / len(stretch))[:, None] * (follow - stretch[0])


def _junction_correction(junction: str, piece: np.ndarray, gap: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """The ``(n, d)`` correction that makes a ``piece`` of ``n >= 2`` frames start ``gap`` away
    from its first frame (and, for ``"smooth"``, with its first step changed by ``dv``); see
    :meth:`BehaviourModel.sample_pieces`."""
    n, t = len(piece), _path_fraction(piece)
    if junction == "linear":
        return (1 - t)[:, None] * gap
    if junction != "smooth":                           # "early", and what "condition" leaves
        return np.clip(1 - 2 * t, 0, 1)[:, None] * gap
    return _half_fade(t)[:, None] * gap + _velocity_weights(n)[:, None] * dv


class BehaviourModel(RequiresFit):
    """Bettinger & Cootes' model of behaviour: sub-trajectory groups sequenced by a VLMM.

    ``fit`` segments the trajectory at the nodes where it passes its density modes, resamples
    each node-to-node piece as a ``[s; δ]`` vector, groups the pieces by the variance of their
    points, models each group by PCA with Gaussian parameters, and learns the sequence of
    group labels with a variable length Markov model. ``sample`` runs this backwards.

    Parameters
    ----------
    n_groups : int, default 12
        ``K``, the number of sub-trajectory groups (the VLMM's alphabet). The paper gives no
        value; 12 leaves each group of a 20000-frame video (about a thousand pieces) enough
        members for its PCA while keeping the VLMM's alphabet small for its counts. Must not
        exceed the number of pieces found.
    n_neighbours, every : int, optional
        Mean shift's ``n`` and ``m``; defaults as in :func:`replicate.behaviour.segmentation.segment`.
    n_samples : int, default 50
        Points per resampled piece (the thesis' 50).
    time_weight : float, optional
        Multiplies the timings (seconds) in the group vectors; see
        :meth:`replicate.behaviour.subtrajectory.SubTrajectories.vectors`. Default: relative to
        the data, the trajectory's spread over the timings' spread (:attr:`time_weight_`), so
        that the model does not depend on the units of the parameters. The paper's raw
        concatenation is ``time_weight=1``.
    group_components : int or float, default 0.95
        Modes kept by each group's PCA (see :class:`replicate.behaviour.groups.GroupModel`).
    group_density : {"frames", "gaussian", "kernel"}, default "frames"
        What each group draws its PCA parameters from (see
        :class:`replicate.behaviour.groups.GroupModel`): the Gaussian of the members' frames
        (each member weighed by its duration), with durations drawn from the members', so
        that a group's long pieces keep their share of its frames and of its spread; the
        paper's Gaussian, each member weighed once; or a kernel density on the members with
        the same mean and variance. On the real clip ``cap12_edit`` the paper's Gaussian
        spread mode 4 0.72 times as wide as the data (a 74-frame look-away, one of a group's
        20 members, carries 40% of that mode's squared spread), and its dlib landmarks' mode 5
        0.56 times.
    timing_floor : float, optional
        The smallest time step of a generated piece, as a fraction of its mean step, in
        ``[0, 1)`` (see :func:`replicate.behaviour.subtrajectory.piece_to_frames`). Default:
        from the data, :func:`default_timing_floor` (0.07-0.16 on the book's videos). 0 makes
        drawn timings monotone by their running maximum alone (the paper's "make δ monotone"),
        which merges the points of a stretch where a draw runs backwards in time into one
        instant: a jump, often at a piece's end, that raised the junction/within step ratio.
    max_depth, p_min, epsilon, divergence, gamma_min :
        The VLMM's ``L``, ``P_min``, ``ε``, ``D`` and ``γ_min``; defaults and their reasons in
        :class:`replicate.behaviour.vlmm.VLMM` (4, 0.01, 0.01, "matusita", 0).
    residual_process : bool, default True
        Generate the residual ``R`` of equation 2 that the groups' kept modes do not model: the
        frame-by-frame misfit of each member to its group's modes (:attr:`residuals_`). Each
        generated piece takes a stretch of its group's misfits, as many frames long as the
        piece, from a random start (a block bootstrap). The group PCA keeps 95% of each group's
        variance; the 5% it drops is mostly the frame-to-frame detail of the recording
        (tracking noise, quick small movements), without which generated pieces are smoother
        than the data (0.53-0.79 of the acceleration power above 5 Hz on V2 and the real
        clips). The group's own misfits keep what one process fitted to all of them lost:
        their level in that group, their heavy tails, and their links to the motion. One AR(2)
        process fitted to every misfit, run over the whole trajectory, added noise to the still
        frames as to the moving ones, and cost held-out speed overlap against the pieces laid
        end to end (8 seeds: V2 -0.011, R1 -0.007, R2 -0.004); these cost none (Table 1's
        seeds: V2 +0.001 +- 0.001, R1 +0.003, R2 +0.005, V1 +0.005, the stress row +0.031; the
        parts one by one: ``bench/residual_sources.py``).
        False reproduces the paper's ``R`` = junction correction only.
    group_band : float, optional
        The frequencies (Hz) the groups model: they are fitted to the trajectory passed
        through a low-pass at ``group_band`` Hz, and the members' misfits, taken against the
        trajectory itself, carry what lies above. 0 fits them to every frequency. Default: from
        the data, :func:`default_group_band` (5 Hz where the frame steps are negatively
        correlated, as measurement noise makes them, else 0); where that is 0 and the model has
        its residual process, the fit then checks the groups: if :data:`CHECK_FRAMES` frames
        generated from them do not keep 0.7 of the data's acceleration power above 5 Hz (the
        jitter claim's lower bound, :data:`~replicate.measures.HIGH_FREQUENCY_BOUNDS`) by more
        than two standard errors (:func:`~replicate.measures.verdict`: the claim's verdict,
        so that one draw's luck does not decide), they are fitted again below 5 Hz, and that
        fit is kept if its power is nearer the data's (in ratio). Kept modes can absorb noise
        that is not strong enough to turn the steps' correlation negative, and drawn pieces do
        not give it back: on a known model's trajectory plus white noise of 10% and 15% of its
        spread (step autocorrelation +0.41, +0.13), every frequency gave back 0.73 +- 0.03
        (other draws: 0.63-0.71) and 0.65 +- 0.03 of the data's power above 5 Hz, the band
        0.96-1.05. The book's AAM trajectories read 0.87-1.27 (standard errors 0.05-0.13) and
        keep every frequency, which serves them better held out (fitted below 5 Hz they lost
        0.011-0.026 of held-out speed overlap, and overshot, 1.4-1.6, on the real clips' folds);
        R1's 60% split reads 0.74 +- 0.05, within two standard errors of 0.7, and takes the band.
    junction : {"smooth", "early", "linear", "condition", "none"}, default "smooth"
        How :meth:`sample`'s pieces meet (see :meth:`sample_pieces`).

    Attributes
    ----------
    segmentation_ : Segmentation
        Modes and nodes of the training trajectory.
    pieces_ : (n_pieces, 2) int ndarray
        Inclusive (start, end) frames of the pieces used: node to next node, without those that
        straddle a boundary between the sequences given by ``lengths``.
    labels_ : (n_pieces,) int ndarray
        Group of each piece, in ``[0, n_groups)``.
    label_lengths_ : (n_runs,) int ndarray
        Lengths of the runs of consecutive pieces (no gap between one's end and the next's
        start), the label sequences the VLMM learned from.
    grouping_ : GroupingResult
    groups_ : list of GroupModel
        One per group, fitted on its members' ``[s; δ]`` vectors.
    vlmm_ : VLMM
    time_weight_ : float
        The timing weight used.
    timing_floor_ : float
        The smallest time step of a generated piece used, relative to its mean step.
    group_band_ : float
        The band the groups were fitted to (Hz; 0 for every frequency).
    high_frequency_checks_ : dict
        The fit's checks of its groups (see ``group_band``): ``{band: (power, se)}``, the generated
        acceleration power above 5 Hz against the data's of the groups fitted below ``band`` Hz
        (0: every frequency), and its standard error; empty where no check ran.
    residuals_ : list of (n_k, d) ndarray, or None
        Per group, its members' misfits (each piece's frames minus its projection on the
        group's kept modes, at its own timings, without its last frame, the next piece's
        first), concatenated in order, each continuing the previous (see ``_member_misfits``);
        None when ``residual_process`` is False.
    fps_ : float
    d_ : int
        Number of parameters per frame.

    References
    ----------
    F. Bettinger and T. F. Cootes, "A model of facial behaviour", FG 2004, sections 3.3-3.6.
    D. Ron, Y. Singer and N. Tishby, "The power of amnesia", Machine Learning 25, 1996.

    Examples
    --------
    >>> import numpy as np
    >>> from replicate.behaviour import BehaviourModel
    >>> t = np.arange(500) / 25
    >>> Y = np.c_[np.sin(2 * t) * (1 + (t > 10)), np.cos(3 * t)]
    >>> Y = Y + 0.02 * np.random.default_rng(0).standard_normal(Y.shape)
    >>> model = BehaviourModel(n_groups=3).fit(Y, fps=25)
    >>> model.n_groups_, len(model.pieces_)
    (3, 37)
    >>> generated, labels = model.sample(200, rng=0)
    >>> generated.shape, sorted(set(labels.tolist())) == [0, 1, 2]
    ((200, 2), True)
    """

    _fit_call = "fit(Y, fps)"

    def __init__(self, n_groups: int | None = None, n_neighbours: int | None = None, every: int | None = None,
                 n_samples: int = 50, time_weight: float | None = None, group_components: int | float = 0.95,
                 group_density: str = "frames", timing_floor: float | None = None, max_depth: int = 4,
                 p_min: float | None = None, epsilon: float | None = None,
                 divergence: str = "matusita", gamma_min: float = 0.0, residual_process: bool = True,
                 group_band: float | None = None, junction: str = "smooth"):
        self.n_groups = n_groups
        self.n_neighbours = n_neighbours
        self.every = every
        self.n_samples = n_samples
        self.time_weight = time_weight
        self.group_components = group_components
        self.group_density = group_density
        self.timing_floor = timing_floor
        self.max_depth = max_depth
        self.p_min = p_min
        self.epsilon = epsilon
        self.divergence = divergence
        self.gamma_min = gamma_min
        self.residual_process = residual_process
        self.group_band = group_band
        self.junction = junction

    def get_params(self) -> dict:
        """The constructor's settings, as a dict."""
        return {k: getattr(self, k) for k in (
            "n_groups", "n_neighbours", "every", "n_samples", "time_weight", "group_components",
            "group_density", "timing_floor", "max_depth", "p_min", "epsilon", "divergence", "gamma_min",
            "residual_process", "group_band", "junction")}

    def fit(self, Y, fps: float, lengths=None, segmentation: Segmentation | None = None) -> "BehaviourModel":
        """Learn the model from a trajectory.

        Parameters
        ----------
        Y : (n_frames, n_params) ndarray
            Appearance parameters, one row per frame; several sequences concatenated if
            ``lengths`` is given.
        fps : float
            Frames per second.
        lengths : (n_sequences,) int ndarray, optional
            Frames in each sequence; no piece and no VLMM context crosses a boundary.
        segmentation : Segmentation, optional
            Nodes already found on these frames, used instead of mean shift on ``Y`` (which
            ``n_neighbours`` and ``every`` then do not enter): another model's
            ``segmentation_``, such as that of the appearance alone for a model of appearance
            and head pose (:func:`replicate.generators.generate_with_pose`).

        Returns
        -------
        self

        Raises
        ------
        ValueError
            For NaN in ``Y``, no parameters, ``fps <= 0``, too few frames, or more groups than
            pieces.
        """
        Y, fps = as_trajectory(Y), check_fps(fps)
        lengths = sequence_lengths(lengths, len(Y))
        check_scale(Y)
        if self.group_density not in DENSITIES:
            raise InputError(f"group_density={self.group_density!r} must be one of {DENSITIES}")
        if self.group_band is not None and (isinstance(self.group_band, bool) or not isinstance(self.group_band, (int, float))
                                            or not 0 <= self.group_band < fps / 2):
            raise InputError(f"group_band={self.group_band!r} must be 0 (every frequency) or a frequency in Hz "
                             f"below half the frame rate ({fps / 2:g})")
        if self.timing_floor is not None and not 0 <= self.timing_floor < 1:
            raise InputError(f"timing_floor={self.timing_floor} must lie in [0, 1) "
                             "(a fraction of the mean time step)")
        K = 1 if self.n_groups is None else check_count(self.n_groups, "n_groups")
        # K pieces need K + 1 nodes on distinct frames
        if len(Y) < K + 1:
            raise InputError(f"Y has {len(Y)} frames; at least n_groups + 1 = {K + 1} are needed "
                             "(one more node than pieces); pass a longer trajectory or lower n_groups")
        if segmentation is None:
            seg = segment(Y, self.n_neighbours, self.every)
        elif np.shape(segmentation.basin) == (len(Y),):
            seg = segmentation
        else:
            raise InputError(f"segmentation is of {len(segmentation.basin)} frames and Y of {len(Y)}: "
                             "pass the segmentation of the same frames")
        seq = np.repeat(np.arange(len(lengths)), lengths)
        pieces = seg.pieces()
        pieces = pieces[seq[pieces[:, 0]] == seq[pieces[:, 1]]]
        K = default_n_groups(len(pieces)) if self.n_groups is None else K
        if len(pieces) < max(K, 1):
            raise InputError(f"n_groups={K} exceeds the {len(pieces)} sub-trajectories found in "
                             f"{len(Y)} frames; lower n_groups to at most {len(pieces)}, lower "
                             "n_neighbours (more nodes), or pass a longer trajectory")
        p_min = default_p_min(len(pieces)) if self.p_min is None else self.p_min
        epsilon = default_p_min(len(pieces)) if self.epsilon is None else self.epsilon
        band = default_group_band(Y, fps, lengths) if self.group_band is None else float(self.group_band)
        self._fit_groups(Y, fps, lengths, seg, pieces, K, p_min, epsilon, band)
        self.high_frequency_checks_ = {}
        if self.group_band is None and band == 0 and self.residual_process:
            # the groups may have kept the data's high frequencies in modes whose draws do not
            # give them back: then try them below the band, where the misfits carry those, and
            # keep whichever fit gives back the power nearer the data's. One draw's power has
            # seed noise: the band is tried unless every frequency keeps the lower bound by the
            # claim's own verdict
            checks = self.high_frequency_checks_ = {0.0: self._generated_high_frequencies(Y, lengths)}
            power, se = checks[0.0]
            if verdict(power - HIGH_FREQUENCY_BOUNDS[0], se) != "holds":
                every = dict(vars(self))
                below = min(GROUP_BAND, fps / 5)
                self._fit_groups(Y, fps, lengths, seg, pieces, K, p_min, epsilon, below)
                checks[below] = self._generated_high_frequencies(Y, lengths)
                if abs(np.log(checks[below][0])) >= abs(np.log(power)):
                    vars(self).update(every)          # (whose high_frequency_checks_ is checks)
        return self

    def _fit_groups(self, Y, fps, lengths, seg, pieces, K, p_min, epsilon, band):
        """Everything :meth:`fit` learns from the pieces, with the groups fitted below ``band`` Hz (0: every frequency)."""
        self.group_band_ = band
        shapes = _low_passed(Y, fps, band, lengths) if band > 0 else Y
        sub = extract_subtrajectories(shapes, pieces, fps, self.n_samples)
        grouping = group_subtrajectories(sub.s.reshape(len(pieces), -1), K)
        self.time_weight_ = self._time_weight(Y, sub.delta)
        self.timing_floor_ = (default_timing_floor(sub.delta) if self.timing_floor is None
                              else float(self.timing_floor))
        vectors = sub.vectors(self.time_weight_)
        groups = [GroupModel(self.group_components, self.group_density).fit(vectors[grouping.labels == k],
                                                                            start_dims=Y.shape[1])
                  for k in range(K)]
        # a one-member group varies its member as the nearest group with members varies: on the
        # 317-frame V1 replaying it verbatim put 5% of the generated frames on training frames
        varied = [g for g in groups if len(g.b_var_)]
        for g in groups:
            if g.n_members_ == 1 and varied:
                g.borrow(min(varied, key=lambda h: np.linalg.norm(h.mean_ - g.mean_)))
        # a run of labels ends where the next piece does not start at this one's end node
        breaks = np.flatnonzero(pieces[1:, 0] != pieces[:-1, 1]) + 1
        label_lengths = np.diff(np.r_[0, breaks, len(pieces)])
        vlmm = VLMM(self.max_depth, p_min, epsilon, self.divergence, self.gamma_min,
                    keep_depth=1).fit(grouping.labels, label_lengths, n_labels=K)
        self.segmentation_, self.pieces_, self.grouping_ = seg, pieces, grouping
        self.labels_, self.label_lengths_ = grouping.labels, label_lengths
        self.groups_, self.vlmm_ = groups, vlmm
        self.fps_, self.d_, self.n_groups_ = fps, Y.shape[1], K
        self.residuals_ = self._member_misfits(Y, sub, vectors) if self.residual_process else None

    def _generated_high_frequencies(self, Y: np.ndarray, lengths: np.ndarray) -> tuple[float, float]:
        """The acceleration power above :data:`GROUP_BAND` Hz (at most a fifth of the frame rate)
        of :data:`CHECK_FRAMES` frames generated with :data:`CHECK_SEED`, against that of ``Y``
        within its sequences (an acceleration across a join is none of the data's), and its
        standard error over :data:`CHECK_BLOCKS` blocks of those frames."""
        above = min(GROUP_BAND, self.fps_ / 5)
        X = self.sample(CHECK_FRAMES, rng=CHECK_SEED)[0]
        data = acceleration_power(Y, self.fps_, above, starts=np.cumsum(lengths)[:-1])
        power = acceleration_power(X, self.fps_, above) / data
        blocks = [acceleration_power(x, self.fps_, above) / data for x in np.array_split(X, CHECK_BLOCKS)]
        return float(power), float(np.std(blocks, ddof=1) / np.sqrt(CHECK_BLOCKS))

    def _member_misfits(self, Y: np.ndarray, sub, vectors: np.ndarray) -> list[np.ndarray]:
        """:attr:`residuals_`: each piece projected on its group's kept modes, turned back into
        frames at its own timings, and subtracted from its frames.

        Laid end to end, one member's misfits would jump to the next's by about twice their
        variance, a step the data do not have (their pieces jump the other way at the same
        frame); so each member's misfits start where the previous member's would have gone on,
        at its dropped last frame (the last member's, for the first: the bank is a loop), the
        shift fading out over the member's first half (:func:`_continued`). On the 20000-frame
        dialog, the jumps raised the generated acceleration power above 5 Hz from 1.24 to 1.27
        times the data's (4 seeds of 20000 frames)."""
        out = []
        for k, g in enumerate(self.groups_):
            idx = np.flatnonzero(self.labels_ == k)
            s, _ = split_vector(g.pca_.inverse_transform(g.pca_.transform(vectors[idx])), self.d_,
                                self.n_samples, self.time_weight_)
            misfits = [Y[a:b + 1] - piece_to_frames(sj, sub.delta[j], self.fps_)
                       for j, sj, (a, b) in zip(idx, s, self.pieces_[idx])]
            out.append(np.concatenate([_continued(r[:-1], misfits[i - 1][-1]) for i, r in enumerate(misfits)]))
        return out

    def _time_weight(self, Y: np.ndarray, delta: np.ndarray) -> float:
        """The weight of the timings in the group vectors: ``time_weight`` if given, else
        :data:`TIME_SCALE` times the ratio of the trajectory's spread (RMS distance of its frames
        to their mean) to the timings' spread, the same whatever the units of the parameters."""
        if self.time_weight is not None:
            return float(self.time_weight)
        points, timing = spread(Y), delta.std()
        return float(TIME_SCALE * points / timing) if points > 0 and timing > 0 else 1.0

    def sample(self, n_frames: int, rng=None) -> tuple[np.ndarray, np.ndarray]:
        """Generate a new trajectory with the model's :attr:`junction`: :meth:`sample_pieces`
        without the pieces' start frames.

        Returns
        -------
        Y : (n_frames, n_params) ndarray
        labels : (n_frames,) int ndarray
            Group of the piece each frame belongs to (the generator's states).
        """
        Y, labels, _ = self.sample_pieces(n_frames, rng, self.junction)
        return Y, labels

    def sample_pieces(self, n_frames: int, rng=None, junction: str = "smooth") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Generate a new trajectory, and say where each generated piece starts.

        Each step draws a group label from the VLMM given the labels so far (the first from its
        root), draws a ``[s; δ]`` vector from that group, and resamples it at frame times.
        Consecutive pieces share their junction frame; the previous piece's copy is dropped.
        How a piece meets the previous one's end ``e`` is ``junction``:

        - ``"smooth"`` (default): the piece starts at ``e``, and both pieces take the mean
          ``v̄ = (v + x_1 - x_0) / 2`` of the previous piece's last step ``v`` and the new
          piece's first as their step at the junction (which is C¹): frame ``i`` of the new
          piece gets ``h₀₀(u_i) (e - x_0) + W h₁₀(i / W) (v̄ - (x_1 - x_0))``, and the previous
          piece's frame ``j`` frames before its end ``W h₁₀(j / W) (v - v̄)``, with the cubic
          Hermite bases ``h₀₀(u) = 2u³ - 3u² + 1`` and ``h₁₀(u) = u³ - 2u² + u`` (taken as 0
          beyond ``u = 1``), ``u_i`` going from 0 at the first frame to 1 half-way along the
          piece's path, and ``W`` = :data:`SMOOTH_FRAMES` frames (at most half the piece). Meeting
          halfway keeps the fast last step into a node (a drawn piece keeps its members')
          from being carried into the next piece, which would make the junction's step larger
          than the steps within pieces.

          Every correction but the velocity's advances with the piece's own path (the distance
          it has covered, as a fraction of its length), not with time: where the piece holds
          still, so does the correction. Spread over time, the gap made the still frames move:
          on V2 the median frame speed of the joined pieces was 1.56 times the data's, against
          1.31 along the path, and the held-out speed overlap with the residual 0.004-0.005
          lower on V1, V2 and the real clips (held-out position 0.001-0.004 higher).
        - ``"early"``: as ``"linear"``, but ``w_i`` falls to 0 half-way along the piece, so
          the correction leaves the second half as drawn; the velocity jumps at the junction
          (on V1, the acceleration power above 5 Hz was 1.9 times the data's).
        - ``"linear"``: the paper's linear residual model adds ``w_i (e - x_0)`` to frame ``i``
          of the piece, ``w_i`` falling linearly along its path from 1 at its first frame to 0
          at its last: the piece starts at ``e`` and keeps its own end.
        - ``"condition"``: the piece is drawn from its group's Gaussian given that it
          starts at ``e`` (:meth:`GroupModel.sample` with ``start``), so it starts there as its
          group's members that start near ``e`` do; the small remainder (what the group's kept
          modes cannot reach) is closed as by ``"early"``. On the book's videos it meets the end as
          smoothly but scores lower in position than ``"linear"`` (Interpretations page).
        - ``"none"``: pieces are laid end to end as drawn, and the trajectory jumps at each
          junction (the paper's Figure 4(b)): no residual at all, neither correction nor misfits.

        With every junction but ``"none"``, each piece gets a stretch of its group's misfits
        (:attr:`residuals_`, if any) added to its frames, after the junction corrections: they
        act on the pieces as their groups model them, and the residual puts back the detail the
        groups' modes miss.

        Parameters
        ----------
        n_frames : int
            Length of the trajectory.
        rng : None, int or numpy.random.Generator
        junction : {"smooth", "early", "linear", "condition", "none"}

        Returns
        -------
        Y : (n_frames, n_params) ndarray
        labels : (n_frames,) int ndarray
            Group of the piece each frame belongs to.
        starts : (n_pieces,) int ndarray
            The frame where each piece starts (0 first); consecutive pieces of one group are
            told apart here, not in ``labels``.

        References
        ----------
        Bettinger & Cootes (2004), section 3.6; the book's method chapter (book/method.md), "Generation".
        """
        return self.sample_junctions(n_frames, rng, (junction,))[junction]

    def sample_junctions(self, n_frames: int, rng=None, junctions=("smooth", "none"), residual: bool | None = None) -> dict:
        """The same drawn pieces joined each way of ``junctions``: for each, what
        :meth:`sample_pieces` returns with that junction and the same ``rng``.

        The labels, the pieces and their residuals are drawn once (every junction but
        ``"condition"`` draws the same ones; ``"condition"`` cannot be mixed with another), so
        that the parts of a generated trajectory can be measured one by one: the pieces as
        drawn (``"none"``, ``residual=False``), the junction corrections (another junction,
        ``residual=False``) and the residual (``residual=True``, with any junction).

        Parameters
        ----------
        n_frames : int
        rng : None, int or numpy.random.Generator
        junctions : sequence of {"smooth", "early", "linear", "condition", "none"}
        residual : bool, optional
            Add the residual (stretches of :attr:`residuals_`, where there are any) to every
            junction's trajectory (True) or to none (False); default as :meth:`sample_pieces`, to every
            junction but ``"none"``. The same ``rng`` draws the same pieces either way.

        Returns
        -------
        dict
            ``{junction: (Y, labels, starts)}``, as :meth:`sample_pieces`.
        """
        check_fitted(self, "groups_", "fit(Y, fps)")
        if int(n_frames) != n_frames or n_frames < 0:
            raise InputError(f"n_frames={n_frames} must be a non-negative integer")
        for junction in junctions:
            if junction not in JUNCTIONS:
                raise InputError(f"junction={junction!r} must be one of {JUNCTIONS}")
        condition = "condition" in junctions
        if condition and len(set(junctions)) > 1:
            raise InputError(f"junctions={tuple(junctions)}: \"condition\" draws its own pieces; sample it alone")
        rng = np.random.default_rng(rng)
        labels, pieces = self._draw_pieces(int(n_frames), rng, condition)
        added = {j: (j != "none") if residual is None else bool(residual) for j in junctions}
        noise = None
        if self.residuals_ is not None and any(added.values()):
            noise = self._draw_residual(labels, pieces, rng)[:int(n_frames)]
        return {j: self._join(labels, pieces, int(n_frames), j, noise if added[j] else None) for j in junctions}

    def _draw_pieces(self, n_frames: int, rng, condition: bool) -> tuple[list[int], list[np.ndarray]]:
        """Group labels and their pieces' frames as drawn (each starting at its own first point),
        until they cover ``n_frames`` (consecutive pieces sharing a frame); with ``condition``,
        each piece is drawn given the previous one's end (which no junction moves)."""
        labels, pieces, history, total, end = [], [], [], 0, None
        while total < n_frames:
            k = self.vlmm_.next_label(history, rng)
            history.append(k)
            v = self.groups_[k].sample(rng=rng, start=end if condition else None)
            s, delta = split_vector(v, self.d_, self.n_samples, self.time_weight_)
            piece = piece_to_frames(s, delta, self.fps_, self.timing_floor_)
            labels.append(k)
            pieces.append(piece)
            end = piece[-1]
            total += len(piece) - 1
        return labels, pieces

    def _draw_residual(self, labels: list[int], pieces: list[np.ndarray], rng) -> np.ndarray:
        """For each drawn piece but its last frame (the next one's first), as many consecutive
        frames of its group's misfits (:attr:`residuals_`, taken as a loop) from a uniformly
        drawn start: ``(sum of len(piece) - 1, d) ndarray``.

        Each stretch after the first is shifted to start where the previous one would have gone
        on (its last value plus its series' next step), the shift fading out over the stretch's
        first half as a junction's gap does: two misfits drawn apart differ by about twice their
        variance, and the step between them raised the junction/within step ratio on the real
        clips from 1.0 to 1.6."""
        sizes = np.array([len(r) for r in self.residuals_])[labels]
        starts = (rng.random(len(labels)) * sizes).astype(int)
        out, follow = [np.zeros((0, self.d_))], None
        for k, piece, a, n in zip(labels, pieces, starts, sizes):
            bank, m = self.residuals_[k], len(piece) - 1
            r = bank[(a + np.arange(m)) % n]
            if follow is not None:
                r = _continued(r, follow)
            follow = r[-1] + bank[(a + m) % n] - bank[(a + m - 1) % n]
            out.append(r)
        return np.concatenate(out)

    def _join(self, labels: list[int], pieces: list[np.ndarray], n_frames: int, junction: str,
              residual: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Drawn pieces joined by ``junction`` (:meth:`sample_pieces`), plus ``residual``, the
        pieces' ``(n_frames, d)`` residual (:meth:`_draw_residual`), where given."""
        if not pieces:
            return np.zeros((0, self.d_)), np.zeros(0, int), np.zeros(0, int)
        frames, end, velocity = [], None, None
        for piece in pieces:
            if junction != "none" and end is not None:
                if junction == "smooth":
                    # both pieces bend to the mean of their velocities at the junction
                    # (the previous piece, mirrored: its end frame, dropped from frames, keeps weight 0)
                    target = (velocity + piece[1] - piece[0]) / 2
                    frames[-1] = frames[-1] + _velocity_weights(len(frames[-1]) + 1)[:0:-1, None] * (velocity - target)
                    velocity = target
                piece = piece + _junction_correction(junction, piece, end - piece[0],
                                                     velocity - (piece[1] - piece[0]))
            end, velocity = piece[-1], piece[-1] - piece[-2]
            frames.append(piece[:-1])
        lengths = np.array([len(p) - 1 for p in pieces])
        Y = np.concatenate(frames)[:n_frames]
        if residual is not None:
            Y = Y + residual
        return Y, np.repeat(labels, lengths)[:n_frames], np.r_[0, np.cumsum(lengths)[:-1]]

    def save(self, path: str | os.PathLike):
        """Save as one ``path.npz`` archive (segmentation, labels and every group's arrays, with the
        settings, frame rate and VLMM as its JSON entry) through :func:`replicate.io.save_model`;
        returns its path."""
        check_fitted(self, "groups_", "fit(Y, fps)")
        check_model(self)
        # the Segmentation's array fields go to the npz, its settings to the JSON
        seg = {f.name: getattr(self.segmentation_, f.name) for f in dataclasses.fields(self.segmentation_)}
        arrays = {f"seg_{k}": v for k, v in seg.items() if isinstance(v, np.ndarray)}
        arrays.update(pieces=self.pieces_, labels=self.labels_, label_lengths=self.label_lengths_,
                      merges=self.grouping_.merges, group_variances=self.grouping_.variances)
        for k, g in enumerate(self.groups_):
            arrays.update(g.to_arrays(f"group{k}_"))
        if self.residuals_ is not None:
            arrays.update(residuals=np.concatenate(self.residuals_),
                          residual_lengths=np.array([len(r) for r in self.residuals_]))
        meta = {"params": _plain(self.get_params()), "fps": self.fps_, "d": self.d_, "time_weight": self.time_weight_,
                "timing_floor": self.timing_floor_, "group_band": self.group_band_,
                "high_frequency_checks": {str(b): list(r) for b, r in self.high_frequency_checks_.items()},
                "segmentation": _plain({k: v for k, v in seg.items() if not isinstance(v, np.ndarray)}),
                "vlmm": self.vlmm_.to_dict()}
        return save_model(path, _KIND, arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BehaviourModel":
        """Load a model written by :meth:`save`."""
        return read_model(path, _KIND, cls._from_arrays)

    @classmethod
    def _from_arrays(cls, arrays: dict, meta: dict) -> "BehaviourModel":
        unknown = sorted(set(meta["params"]) - set(cls().get_params()))
        if unknown:
            raise InputError(f"params has settings this version does not know ({', '.join(map(str, unknown))}): "
                             "the archive was written by another version; fit the model again")
        if meta["params"].get("group_density") not in DENSITIES:
            raise InputError(f"params.group_density is {meta['params'].get('group_density')!r}, which this version "
                             f"does not know (it knows {', '.join(DENSITIES)}): the archive was written by another "
                             "version; fit the model again")
        model = cls(**meta["params"])
        model.segmentation_ = Segmentation(**{k[4:]: v for k, v in arrays.items() if k.startswith("seg_")},
                                           **meta["segmentation"])
        model.pieces_, model.labels_ = arrays["pieces"], arrays["labels"]
        model.label_lengths_ = arrays["label_lengths"]
        model.grouping_ = GroupingResult(arrays["labels"], arrays["merges"], arrays["group_variances"])
        model.groups_ = [GroupModel.from_arrays(arrays, f"group{k}_") for k in range(len(model.grouping_.variances))]
        model.vlmm_ = VLMM.from_dict(meta["vlmm"])
        model.fps_, model.d_, model.time_weight_ = float(meta["fps"]), int(meta["d"]), float(meta["time_weight"])
        model.timing_floor_ = float(meta["timing_floor"])
        model.group_band_ = float(meta["group_band"])
        checks = meta.get("high_frequency_checks", {})
        if not all(isinstance(r, list) and len(r) == 2 for r in checks.values()):
            raise InputError("high_frequency_checks are not (power, standard error) pairs: the archive was written "
                             "by another version; fit the model again")
        model.high_frequency_checks_ = {float(b): (float(r[0]), float(r[1])) for b, r in checks.items()}
        model.residuals_ = None
        if "residuals" in arrays:
            R, lengths = arrays["residuals"], arrays["residual_lengths"]
            if lengths.ndim != 1 or lengths.dtype.kind not in "iu" or (lengths < 1).any() or lengths.sum() != len(R):
                raise InputError(f"residual_lengths must be whole numbers of at least 1 adding up to the "
                                 f"{len(R)} rows of residuals")
            model.residuals_ = np.split(R, np.cumsum(lengths)[:-1])
        model.n_groups_ = len(model.groups_)
        check_model(model)
        return model
