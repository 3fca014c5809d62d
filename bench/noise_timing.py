"""Where a noisy trajectory's high frequencies go in the groups: the reconstructions and their timings.

The known model of ``tests/test_behaviour_model.py`` (``known_sample``: the paper's Gaussian
groups) gives a 6000-frame sample; white noise of ``--level`` times each parameter's spread is added, and the default model
is fitted to it. Printed, as shares of the data's acceleration power above 5 Hz within its pieces
(accelerations across a node left out):

- the members resampled (50 points in arc length) and played back at their own timings;
- the members' reconstructions by their group's kept modes, at their own timings, and their misfits;
- the same reconstructions played through the generation path, with the timings the kept modes
  reconstruct (made monotone, floored);
- the groups' draws, one for each piece in the training's order of labels;
- and the generated trajectory's parts (:func:`replicate.jitter.jitter_sources`).

A gap between the second and the third is what the timings lose: the noise the kept modes hold,
replayed at their smoothed timings, is slowed.

    python bench/noise_timing.py [--level 0.1]
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from replicate.behaviour import BehaviourModel
from replicate.behaviour.groups import split_vector
from replicate.behaviour.subtrajectory import extract_subtrajectories, piece_to_frames
from replicate.jitter import jitter_sources
from replicate.measures import acceleration_power

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_behaviour_model import FPS, known_sample  # noqa: E402  (the tests' known behaviour model)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--level", type=float, default=0.1)
    args = ap.parse_args()
    sample = known_sample()
    Y = sample + args.level * sample.std(axis=0) * np.random.default_rng(2).standard_normal(sample.shape)
    model = BehaviourModel().fit(Y, FPS)
    pieces = model.pieces_
    sub = extract_subtrajectories(Y, pieces, FPS, model.n_samples)
    vectors = sub.vectors(model.time_weight_)
    reconstructed = np.empty_like(vectors)
    for k, group in enumerate(model.groups_):
        members = model.labels_ == k
        reconstructed[members] = group.pca_.inverse_transform(group.pca_.transform(vectors[members]))
    a0, a1 = pieces[0, 0], pieces[-1, 1]
    starts = pieces[:, 0] - a0
    data = acceleration_power(Y[a0:a1 + 1], FPS, 5.0, starts=starts)

    def at_own_timings(v):
        out = np.empty_like(Y)
        s, _ = split_vector(v, model.d_, model.n_samples, model.time_weight_)
        for (a, b), sj, dj in zip(pieces, s, sub.delta):
            out[a:b + 1] = piece_to_frames(sj, dj, FPS)
        return acceleration_power(out[a0:a1 + 1], FPS, 5.0, starts=starts) / data, out

    def through_generation(v):
        s, d = split_vector(v, model.d_, model.n_samples, model.time_weight_)
        frames = [piece_to_frames(sj, dj, FPS, model.timing_floor_)[:-1] for sj, dj in zip(s, d)]
        at = np.cumsum([0] + [len(f) for f in frames])[:-1]
        return acceleration_power(np.concatenate(frames), FPS, 5.0, starts=at) / data

    members, _ = at_own_timings(vectors)
    own, R = at_own_timings(reconstructed)
    misfit = acceleration_power((Y - R)[a0:a1 + 1], FPS, 5.0, starts=starts) / data
    rng = np.random.default_rng(0)
    draws = np.stack([model.groups_[k].sample(rng=rng) for k in model.labels_])
    print(f"noise {args.level:.0%} of the spread; {len(pieces)} pieces, groups on "
          f"{'every frequency' if model.group_band_ == 0 else f'the band below {model.group_band_:g} Hz'}")
    print(f"members resampled, at their own timings:            {members:.3f}")
    print(f"reconstructions at their own timings / misfits:     {own:.3f} / {misfit:.3f}")
    print(f"reconstructions through the generation path:        {through_generation(reconstructed):.3f}")
    print(f"the groups' draws through the generation path:      {through_generation(draws):.3f}")
    parts = jitter_sources(model, Y, FPS, seeds=(3, 4))
    print("generated, seeds 3-4:", ", ".join(f"{k} {m:.3f}" for k, (m, _) in parts.items()))


if __name__ == "__main__":
    main()
