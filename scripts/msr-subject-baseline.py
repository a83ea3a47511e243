"""The person's own baseline on MSRDailyActivity3D, scored on the training subjects alone.

Session 31's experiment for issue 16: the Fourier pyramid of session 25 (the 15 joints our model
uses, each from the torso and each pair apart, on the neck-torso scale; the magnitudes of the
lowest 4 Fourier terms per segment of a 3-level pyramid, divided by the segment's frames), a
linear SVM (C = 0.1) on min-max scaled values, scored by leave-one-subject-out among the five
training subjects (1, 3, 5, 7, 9): no test subject is read. Beside it, the same with every
descriptor centred on its person's mean descriptor (`subject-centred`), divided by its spread
too (`subject-standardised`), or centred per person and repetition (`subject-session-centred`,
which also knows which recordings were made seated), or centred on the person's own two
`sit still` recordings (`calibrated on sit still`: what a robot could ask a resident to do
once; scored without them, as is the baseline beside it). The centring uses the held-out person's
own recordings, unlabelled: it is transductive, and it assumes the person was seen doing every
activity equally often. EVALUATION.md, "The Fourier head", gives the figures.

    pip install numpy scikit-learn
    python3 scripts/msr-subject-baseline.py
"""
import glob
import lzma
import os

import numpy as np
from sklearn.preprocessing import MinMaxScaler
from sklearn.svm import LinearSVC

D = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "MSRDailyActivity3D", "skeleton_proj")
# NiTE-15-like subset of Kinect v1 joints (1-based): head, neck, torso, arms, legs
J15 = [4, 3, 2, 5, 6, 8, 9, 10, 12, 13, 14, 16, 17, 18, 20]


def load(path):
    a = np.loadtxt(lzma.open(path))
    n = int(a[:, 0].max())
    s = a[:, 2:5].reshape(n, 20, 3)
    # untracked joints (not finite) keep their last tracked place, as the reader repairs them
    for f in range(n):
        bad = ~np.isfinite(s[f]).all(axis=1)
        if bad.any():
            s[f, bad] = s[f - 1, bad] if f > 0 else 0.0
    return s


def descriptor(s):
    s = s[:, [j - 1 for j in J15], :]
    torso = s[:, 2:3, :]
    scale = np.linalg.norm(s[:, 1] - s[:, 2], axis=1).mean() + 1e-6
    iu = np.triu_indices(15, 1)
    x = np.concatenate([((s - torso) / scale).reshape(len(s), -1),
                        ((s[:, iu[0]] - s[:, iu[1]]) / scale).reshape(len(s), -1)], axis=1)
    out, n = [], len(x)
    for level in range(3):
        k = 2 ** level
        for j in range(k):
            seg = x[j * n // k:max((j + 1) * n // k, j * n // k + 1)]
            f = np.abs(np.fft.rfft(seg, axis=0))[:4] / len(seg)
            out.append(np.vstack([f, np.zeros((4 - len(f), f.shape[1]))]).ravel())
    return np.concatenate(out)


files = sorted(glob.glob(D + "/*.txt.xz"))
meta = np.array([[int(os.path.basename(f)[i:i + 2]) for i in (1, 5, 9)] for f in files])
y, subj, rep = meta[:, 0], meta[:, 1], meta[:, 2]
train_subjects = [1, 3, 5, 7, 9]
keep = np.isin(subj, train_subjects)
X = np.stack([descriptor(load(f)) for f, k in zip(files, keep) if k])
y, subj, rep = y[keep], subj[keep], rep[keep]


def per_group(X, groups, spread):
    Z = X.copy()
    for g in np.unique(groups, axis=0):
        m = (groups == g).all(axis=1)
        Z[m] = X[m] - X[m].mean(0)
        if spread:
            Z[m] /= X[m].std(0) + 1e-3
    return Z


variants = {
    "baseline": X,
    "subject-centred": per_group(X, subj[:, None], False),
    "subject-standardised": per_group(X, subj[:, None], True),
    "subject-session-centred": per_group(X, np.stack([subj, rep], 1), False),
}
SIT_STILL = 9
calibrated = X.copy()
for s in train_subjects:
    m = subj == s
    calibrated[m] = X[m] - X[m & (y == SIT_STILL)].mean(0)


def score(Z, scored):
    right = n = 0
    for s in train_subjects:
        tr, te = subj != s, (subj == s) & scored
        scaler = MinMaxScaler().fit(Z[tr])
        clf = LinearSVC(C=0.1, max_iter=20000).fit(scaler.transform(Z[tr]), y[tr])
        right += (clf.predict(scaler.transform(Z[te])) == y[te]).sum()
        n += te.sum()
    return right, n


rows = [(name, Z, np.ones(len(y), bool)) for name, Z in variants.items()]
rows += [("baseline, without sit still", X, y != SIT_STILL),
         ("calibrated on sit still", calibrated, y != SIT_STILL)]
for name, Z, scored in rows:
    right, n = score(Z, scored)
    print(f"{name:28s} leave-one-training-subject-out {right}/{n} = {right / n:.3f}")
