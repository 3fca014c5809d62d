"""High frequencies of noisy data: a known behaviour model's trajectory plus white measurement
noise, generated with the groups on every frequency, on the band below 5 Hz, and by the default rule.

The known model is the paper's Gaussian groups fitted to an action grammar (``known_sample`` of
``tests/test_behaviour_model.py``); its 6000-frame sample gets noise of each ``--levels`` times each
parameter's spread. Printed per level and band: the steps' lag-1 autocorrelation (the default
fits the groups to the band below 5 Hz where it is negative, or where groups fitted to every
frequency do not keep 0.7 of the data's power above 5 Hz by two standard errors, and that is nearer
the data's), the acceleration power above 5 Hz
of the generated trajectories against the data's (target 0.7-1.3), and the speed overlap with the
data, over ``--seeds``.

    python bench/noise_band.py [--levels 0 0.05 0.1 0.2 0.3] [--seeds 3 4]
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from replicate.behaviour import BehaviourModel
from replicate.behaviour.model import GROUP_BAND, step_autocorrelation
from replicate.compare import compare
from replicate.measures import high_frequency_ratio

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_behaviour_model import FPS, known_sample  # noqa: E402  (the tests' known behaviour model)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", type=float, nargs="+", default=[0.0, 0.05, 0.1, 0.2, 0.3])
    ap.add_argument("--seeds", type=int, nargs="+", default=[3, 4])
    args = ap.parse_args()
    sample = known_sample()
    print("| noise | step autocorrelation | groups on | power above 5 Hz | speed overlap |")
    print("|---|---|---|---|---|")
    for level in args.levels:
        Y = sample + level * sample.std(axis=0) * np.random.default_rng(2).standard_normal(sample.shape)
        for title, band in (("every frequency", 0.0), (f"below {GROUP_BAND:g} Hz", GROUP_BAND), ("the default rule", None)):
            model = BehaviourModel(group_band=band).fit(Y, FPS)
            X = [model.sample(len(Y), rng=s)[0] for s in args.seeds]
            power = [high_frequency_ratio(x, Y, FPS) for x in X]
            speed = np.mean([compare(Y, x)["speed"].mu for x in X])
            name = title if band is not None else f"{title} ({'below 5 Hz' if model.group_band_ else 'every frequency'})"
            print(f"| {level:.0%} | {step_autocorrelation(Y):+.2f} | {name} | "
                  f"{min(power):.2f}-{max(power):.2f} | {speed:.3f} |", flush=True)


if __name__ == "__main__":
    main()
