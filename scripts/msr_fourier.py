"""What the MSRDailyActivity3D prototypes share: the recordings' reader and session 25's Fourier pyramid.

Imported by `msr-parts.py` and `msr-combined.py` (session 37's and 39's experiments for issue 16):
the 15 joints our model uses, their mirror, the five training subjects, and the descriptor of a
set of joints (each from the torso and each pair apart, on the neck-torso scale; per segment of
a 3-level pyramid the magnitudes of the lowest 4 Fourier terms, divided by the segment's frames).
"""
import glob
import lzma
import os

import numpy as np

D = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "MSRDailyActivity3D", "skeleton_proj")
# NiTE-15-like subset of Kinect v1 joints (1-based): head, neck, torso, arms, legs
J15 = [4, 3, 2, 5, 6, 8, 9, 10, 12, 13, 14, 16, 17, 18, 20]
# the same 15, mirrored: left and right swapped
SWAP = [0, 1, 2, 6, 7, 8, 3, 4, 5, 12, 13, 14, 9, 10, 11]
TRAIN_SUBJECTS = [1, 3, 5, 7, 9]


def load(path):
    a = np.loadtxt(lzma.open(path))
    n = int(a[:, 0].max())
    s = a[:, 2:5].reshape(n, 20, 3)
    # untracked joints (not finite) keep their last tracked place, as the reader repairs them
    for f in range(n):
        bad = ~np.isfinite(s[f]).all(axis=1)
        if bad.any():
            s[f, bad] = s[f - 1, bad] if f > 0 else 0.0
    return s[:, [j - 1 for j in J15], :]


def pyramid(x):
    out, n = [], len(x)
    for level in range(3):
        k = 2 ** level
        for j in range(k):
            seg = x[j * n // k:max((j + 1) * n // k, j * n // k + 1)]
            f = np.abs(np.fft.rfft(seg, axis=0))[:4] / len(seg)
            out.append(np.vstack([f, np.zeros((4 - len(f), f.shape[1]))]).ravel())
    return np.concatenate(out)


def descriptor(s, part):
    torso = s[:, 2:3, :]
    scale = np.linalg.norm(s[:, 1] - s[:, 2], axis=1).mean() + 1e-6
    p = s[:, part, :]
    iu = np.triu_indices(len(part), 1)
    x = np.concatenate([((p - torso) / scale).reshape(len(s), -1),
                        ((p[:, iu[0]] - p[:, iu[1]]) / scale).reshape(len(s), -1)], axis=1)
    return pyramid(x)


def mirrored(s):
    """`s` mirrored: x negated, left and right swapped."""
    return s[:, SWAP, :] * np.array([-1.0, 1.0, 1.0])


def subjects_and_recordings(subjects):
    """The labels, subjects and skeletons of the recordings of `subjects`, in file order."""
    files = sorted(glob.glob(D + "/*.txt.xz"))
    meta = np.array([[int(os.path.basename(f)[i:i + 2]) for i in (1, 5, 9)] for f in files])
    keep = np.isin(meta[:, 1], subjects)
    return meta[keep, 0], meta[keep, 1], [load(f) for f, k in zip(files, keep) if k]
