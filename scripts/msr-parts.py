"""Body parts voting together on MSRDailyActivity3D, scored on the training subjects alone.

Session 37's experiment for issue 16, after the actionlet idea (Wang et al. 2012: activities
differ in which joints move, so let parts of the body vote) with skeletons only: session 25's
Fourier pyramid (the 15 joints our model uses, each from the torso and each pair apart, on the
neck-torso scale; the magnitudes of the lowest 4 Fourier terms per segment of a 3-level pyramid,
divided by the segment's frames) of the whole body and of parts of it (each arm with the head,
neck and torso; both arms; the legs with the torso), one linear SVM (C = 0.1) per part on min-max
scaled values, their one-vs-rest decision values added. Scored by leave-one-subject-out among the
five training subjects (1, 3, 5, 7, 9): no test subject is read. `--mirror` trains on mirrored
copies too (x negated, left and right swapped) and adds the test recording's mirrored votes, as
the Rust heads do. `--ovo` (session 38) adds each model's one-vs-one vote shares instead (SVC on
a linear kernel), as the Rust heads' SVM votes: the gain is lost, which is why the Rust parts'
head (`HeadChoice::Parts`) trains one-vs-rest SVMs. EVALUATION.md, "The body's parts voting
together", gives the figures.

    pip install numpy scikit-learn
    python3 scripts/msr-parts.py
    python3 scripts/msr-parts.py --mirror
    python3 scripts/msr-parts.py --mirror --ovo
"""
import sys

import numpy as np
from sklearn.preprocessing import MinMaxScaler
from sklearn.svm import SVC, LinearSVC

from msr_fourier import TRAIN_SUBJECTS, descriptor, mirrored, subjects_and_recordings

PARTS = {
    "whole": list(range(15)),
    "left arm": [0, 1, 2, 3, 4, 5],
    "right arm": [0, 1, 2, 6, 7, 8],
    "arms": [0, 1, 2, 3, 4, 5, 6, 7, 8],
    "legs": [2, 9, 10, 11, 12, 13, 14],
}

mirror = "--mirror" in sys.argv
ovo = "--ovo" in sys.argv
y, subj, skel = subjects_and_recordings(TRAIN_SUBJECTS)
X = {name: np.stack([descriptor(s, part) for s in skel]) for name, part in PARTS.items()}
if mirror:
    flipped = [mirrored(s) for s in skel]
    XM = {name: np.stack([descriptor(s, part) for s in flipped]) for name, part in PARTS.items()}


def votes(clf, Z):
    """Each class's share of the one-vs-one votes (`--ovo`) or the one-vs-rest decision values."""
    d = clf.decision_function(Z)
    if not ovo:
        return d
    k = len(clf.classes_)
    out, pair = np.zeros((len(Z), k)), 0
    for a in range(k):
        for b in range(a + 1, k):
            out[:, a] += d[:, pair] > 0
            out[:, b] += d[:, pair] <= 0
            pair += 1
    return out / out.sum(axis=1, keepdims=True)


def right_of(names):
    right = 0
    for s in TRAIN_SUBJECTS:
        tr, te = subj != s, subj == s
        total, classes = 0.0, None
        for name in names:
            Z, labels = X[name][tr], y[tr]
            if mirror:
                Z, labels = np.vstack([Z, XM[name][tr]]), np.concatenate([labels, labels])
            scaler = MinMaxScaler().fit(Z)
            svm = SVC(kernel="linear", C=0.1, decision_function_shape="ovo") if ovo else LinearSVC(C=0.1, max_iter=20000)
            clf = svm.fit(scaler.transform(Z), labels)
            classes = clf.classes_
            total = total + votes(clf, scaler.transform(X[name][te]))
            if mirror:
                total = total + votes(clf, scaler.transform(XM[name][te]))
        right += (classes[np.argmax(total, axis=1)] == y[te]).sum()
    return right


rows = [["whole"], ["whole", "left arm", "right arm", "legs"], ["left arm", "right arm", "legs"]]
if not mirror:
    rows = [["whole"], ["left arm"], ["right arm"], ["arms"], ["legs"],
            ["left arm", "right arm"], ["left arm", "right arm", "legs"],
            ["whole", "left arm", "right arm"], ["whole", "arms"], ["whole", "arms", "legs"]] + rows[1:2]
for names in rows:
    r = right_of(names)
    print(f"{'mirrored: ' if mirror else ''}{'one-vs-one: ' if ovo else ''}{' + '.join(names):40s} {r}/160 = {r / 160:.3f}", flush=True)
