"""tests/fingerprint.py's digests: equal for equal bytes, different for a one-ulp change."""

import numpy as np

from fingerprint import digest, model_arrays


def test_a_digest_sees_the_last_bit_and_not_how_the_frames_came():
    rng = np.random.default_rng(0)
    frames = rng.random((5, 4, 3))
    assert digest(frames[0], frames[1:]) != digest(frames)             # shapes are part of it
    assert digest(iter(list(frames))) == digest(*frames)               # frames one by one, or all
    nudged = frames.copy()
    nudged[2, 1, 0] = np.nextafter(nudged[2, 1, 0], 2)
    assert digest(nudged)["sha1"] != digest(frames)["sha1"]
    assert digest(nudged)["abs_sum"] == np.abs(nudged).sum()


def test_model_arrays_walks_attributes_in_order():
    class Part:
        def __init__(self, a):
            self.b, self.a = a + 1, a

    class Whole:
        def __init__(self):
            self.part, self.name, self.x = Part(np.zeros(2)), "w", np.ones(3)

    got = model_arrays(Whole())
    assert [a.tolist() for a in got] == [[0, 0], [1, 1], [1, 1, 1]]
