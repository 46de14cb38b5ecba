"""t-SNE's threads: the keys do not depend on their number, and the default uses every core only
on long clips."""

from __future__ import annotations

import numpy as np

import keyposes as kp


def test_tsne_keys_do_not_depend_on_the_number_of_threads(sample_motion):
    from keyposes.embedding._tsne import TSNE_DEFAULTS, TSNE_THREADS_MIN_FRAMES, tsne_threads

    # the machine's cores by default on clips long enough for threads to pay; one below
    assert TSNE_DEFAULTS["n_jobs"] is None
    assert tsne_threads(None, TSNE_THREADS_MIN_FRAMES) == -1 and tsne_threads(None, 343) == 1
    assert tsne_threads(2, 343) == 2
    clip = kp.make_clip(sample_motion, stop=161)  # 160 frames: a short clip
    Y = [kp.embed(clip.channels, "tsne", random_state=0, n_jobs=n, max_iter=300) for n in (1, 2)]
    assert np.array_equal(Y[0], Y[1])
    keys = [kp.select(kp.inputs_for(clip, "curves", embedding=y), "curves", kp.Budget()) for y in Y]
    assert np.array_equal(keys[0], keys[1])
