"""The gains found one at a time on MSRDailyActivity3D, tried together, scored on the training subjects alone.

Session 39's experiment for issue 16. Sessions 26 and 37 each found small gains inside the
training folds (session 26: power normalisation, training copies tilted ±10° or cut to their
first and last 80 %; session 37: the body's parts voting, `scripts/msr-parts.py`), each within a
sequence or two per subject, so none was worth a setting alone. This script asks whether they add
up: the whole body and the parts (each arm with the head, neck and torso, the legs with the
torso; session 25's Fourier pyramid each, one-vs-rest linear SVM with C = 0.1 each on min-max
scaled values, decision values added), always with mirrored copies trained and the test's
mirrored view voting (as the Rust heads do), and any of:

  --sqrt   each descriptor value square-rooted before scaling (the magnitudes are ≥ 0);
  --tilt   training copies turned ±10° about the camera's left-right axis (a camera pitched
           otherwise), each also mirrored;
  --cut    training copies of the first and of the last 80 % of the frames, each also mirrored.

Scored by leave-one-subject-out among the five training subjects (1, 3, 5, 7, 9): no test
subject is read. Every combination is printed (about 35 minutes for all 16); EVALUATION.md,
"Session 39", gives the figures: the parts with the tilted and cut copies 0.781, the best of
them, against 0.738 for the parts alone. The Rust heads have the copies as
`ActivityParams::tilt_cut_copies` (`--tilt-cut-copies true`), a candidate of the selection grid.

    pip install numpy scikit-learn
    python3 scripts/msr-combined.py                  # every combination of the three
    python3 scripts/msr-combined.py --tilt --cut     # that one, with and without the parts
"""
import itertools
import sys

import numpy as np
from sklearn.preprocessing import MinMaxScaler
from sklearn.svm import LinearSVC

from msr_fourier import TRAIN_SUBJECTS, descriptor, mirrored, subjects_and_recordings

PARTS = [
    list(range(15)),  # the whole body
    [0, 1, 2, 3, 4, 5],  # left arm
    [0, 1, 2, 6, 7, 8],  # right arm
    [2, 9, 10, 11, 12, 13, 14],  # legs
]


def tilted(s, degrees):
    a = np.radians(degrees)
    r = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    return s @ r.T


def cut(s, first):
    n = max(int(len(s) * 0.8), 1)
    return s[:n] if first else s[len(s) - n:]


def copies(s, tilt, trim):
    """The training copies of one recording: itself, tilted, cut; each also mirrored."""
    out = [s]
    if tilt:
        out += [tilted(s, 10), tilted(s, -10)]
    if trim:
        out += [cut(s, True), cut(s, False)]
    return out + [mirrored(c) for c in out]


def features(s, sqrt):
    out = [descriptor(s, part) for part in PARTS]
    return [np.sqrt(v) for v in out] if sqrt else out


y, subj, skel = subjects_and_recordings(TRAIN_SUBJECTS)


def right_of(sqrt, tilt, trim, parts):
    # per recording: its training copies' features, and its two test views' (itself, mirrored)
    train = [[features(c, sqrt) for c in copies(s, tilt, trim)] for s in skel]
    test = [[features(v, sqrt) for v in (s, mirrored(s))] for s in skel]
    models = range(len(PARTS)) if parts else [0]
    right = 0
    for held in TRAIN_SUBJECTS:
        tr = [i for i in range(len(skel)) if subj[i] != held]
        te = [i for i in range(len(skel)) if subj[i] == held]
        total = 0.0
        for m in models:
            Z = np.stack([c[m] for i in tr for c in train[i]])
            labels = np.concatenate([[y[i]] * len(train[i]) for i in tr])
            scaler = MinMaxScaler().fit(Z)
            clf = LinearSVC(C=0.1, max_iter=20000).fit(scaler.transform(Z), labels)
            for v in range(2):
                total = total + clf.decision_function(scaler.transform(np.stack([test[i][v][m] for i in te])))
        right += (clf.classes_[np.argmax(total, axis=1)] == y[te]).sum()
    return right


only = [a for a in sys.argv[1:] if a.startswith("--")]
for parts in (False, True):
    for sqrt, tilt, trim in itertools.product((False, True), repeat=3):
        chosen = {"--sqrt": sqrt, "--tilt": tilt, "--cut": trim}
        if only and any(chosen[a] != (a in only) for a in chosen):
            continue
        r = right_of(sqrt, tilt, trim, parts)
        name = " + ".join(["whole body and parts" if parts else "whole body"] + [a[2:] for a, on in chosen.items() if on])
        print(f"{name:45s} {r}/160 = {r / 160:.3f}", flush=True)
