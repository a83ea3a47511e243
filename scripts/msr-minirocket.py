"""A learned temporal model on MSRDailyActivity3D, scored on the training subjects alone.

MiniRocket (Dempster et al. 2021: random dilated convolutions over the joint series, the
proportion of positive values per kernel, then a ridge classifier with its penalty chosen by
leave-one-out) over the 15 joints our model uses, relative to the torso on the neck-torso scale
(`rel`; `abs` adds the torso's own path, `vel` the joints' velocities), resampled to T frames.
Scored by leave-one-subject-out among the five training subjects (1, 3, 5, 7, 9): no test
subject is read. `aug` adds training copies tilted +-10 degrees and cut to their first or last
80 % (session 26's best copies for the Fourier pyramid). EVALUATION.md, "The Fourier head",
gives the figures.

    pip install numpy scikit-learn sktime numba
    python3 scripts/msr-minirocket.py rel,relabs,relvel 64,128,200 mini,miniaug,multi
"""
import glob
import lzma
import os
import sys
import time

import numpy as np
from sklearn.linear_model import RidgeClassifierCV
from sklearn.preprocessing import StandardScaler
from sklearn.pipeline import make_pipeline
D = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "MSRDailyActivity3D", "skeleton_proj")
# NITE-15-like subset of Kinect v1 joints (1-based): head, neck(shoulder centre), torso(spine), Ls, Le, Lh(hand), Rs, Re, Rh, Lhip, Lk, Lf, Rhip, Rk, Rf
J15 = [4, 3, 2, 5, 6, 8, 9, 10, 12, 13, 14, 16, 17, 18, 20]
def load(path):
    a = np.loadtxt(lzma.open(path), dtype=np.float64)
    n = int(a[:, 0].max())
    return a[:, 2:5].reshape(n, 20, 3)
def feats(s, T, mode):
    s = s[:, [j - 1 for j in J15], :]
    torso = s[:, 2:3, :]
    scale = np.linalg.norm(s[:, 1] - s[:, 2], axis=1).mean() + 1e-6
    rel = (s - torso) / scale
    x = rel.reshape(len(s), -1)
    if "abs" in mode:
        x = np.concatenate([x, (torso[:, 0] - torso[0, 0]) / scale], axis=1)
    # resample to T frames
    t = np.linspace(0, len(x) - 1, T)
    x = np.stack([np.interp(t, np.arange(len(x)), x[:, c]) for c in range(x.shape[1])])
    if "vel" in mode:
        v = np.gradient(x, axis=1) * 5
        x = np.concatenate([x, v], axis=0)
    return x.astype(np.float32)
files = sorted(glob.glob(D + "/*.txt.xz"))
meta = [(int(os.path.basename(f)[1:3]), int(os.path.basename(f)[5:7])) for f in files]
train = [i for i, (a, s) in enumerate(meta) if s % 2 == 1]
seqs = {i: load(files[i]) for i in train}
y = np.array([meta[i][0] for i in train]); subj = np.array([meta[i][1] for i in train])
from sktime.transformations.panel.rocket import MiniRocketMultivariate, MultiRocketMultivariate
for mode in sys.argv[1].split(","):
  for T in [int(v) for v in sys.argv[2].split(",")]:
    X = np.stack([feats(seqs[i], T, mode) for i in train])
    for kind in sys.argv[3].split(","):
        t0 = time.time(); right = 0
        for s in sorted(set(subj)):
            tr, te = subj != s, subj == s
            Xtr, ytr = X[tr], y[tr]
            if "aug" in kind:
                # training copies: tilted +-10 deg about x, and cut to first / last 80 %
                extra, ey = [], []
                for i in np.where(tr)[0]:
                    seq = seqs[train[i]]
                    for ang in (-10, 10):
                        a = np.radians(ang); R = np.array([[1,0,0],[0,np.cos(a),-np.sin(a)],[0,np.sin(a),np.cos(a)]])
                        extra.append(feats(seq @ R.T, T, mode)); ey.append(y[i])
                    n = len(seq); k = int(n * 0.8)
                    for part in (seq[:k], seq[n-k:]):
                        extra.append(feats(part, T, mode)); ey.append(y[i])
                Xtr = np.concatenate([Xtr, np.stack(extra)]); ytr = np.concatenate([ytr, ey])
            Tr = (MiniRocketMultivariate if kind.startswith("mini") else MultiRocketMultivariate)(random_state=10)
            A = Tr.fit_transform(Xtr); B = Tr.transform(X[te])
            clf = make_pipeline(StandardScaler(with_mean=True), RidgeClassifierCV(alphas=np.logspace(-3, 3, 10)))
            clf.fit(A, ytr); right += (clf.predict(B) == y[te]).sum()
        print(f"{mode} T={T} {kind}: inner score {right}/{len(y)} = {right/len(y):.3f} ({time.time()-t0:.0f}s)", flush=True)
