"""Could the service tell the resident from a visitor by body proportions? Session 31's check.

Per MSRDailyActivity3D recording, the median over its frames of 13 bone lengths (head-neck,
neck-spine, spine-hip, upper arms, forearms, thighs, shins, shoulder and hip widths). The
resident's profile is the mean of their other recordings; the question is whether one of their
recordings is nearer to it (distance in units of the mean within-person spread) than another
person's recording. Printed: how often the resident is picked with no margin, and with a margin
(decide only when one distance is below RATIO times the other; otherwise undecided).

    pip install numpy
    python3 scripts/who-by-bones.py
"""

import glob
import lzma
import os

import numpy as np

D = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "MSRDailyActivity3D", "skeleton_proj")
# Kinect v1 joints (1-based): 1 hip centre, 2 spine, 3 shoulder centre, 4 head, 5-8 left arm,
# 9-12 right arm, 13-16 left leg, 17-20 right leg
BONES = [(3, 4), (3, 2), (2, 1), (5, 6), (6, 7), (9, 10), (10, 11), (13, 14), (14, 15), (17, 18),
         (18, 19), (5, 9), (13, 17)]
OTHERS_PER_PERSON = 4


def load(path):
    a = np.loadtxt(lzma.open(path))
    n = int(a[:, 0].max())
    return a[:, 2:5].reshape(n, 20, 3)


profiles = {}
for f in sorted(glob.glob(D + "/*.xz")):
    b = os.path.basename(f)
    key = (int(b[5:7]), int(b[1:3]), int(b[9:11]))  # subject, activity, repetition
    x = load(f)
    lengths = np.stack([np.linalg.norm(x[:, i - 1] - x[:, j - 1], axis=1) for i, j in BONES], 1)
    tracked = np.isfinite(lengths).all(1) & (x[:, :, 2] > 0).all(1)
    if tracked.sum() >= 10:
        profiles[key] = np.median(lengths[tracked], 0)
people = sorted({k[0] for k in profiles})
by_person = {p: np.array([v for k, v in profiles.items() if k[0] == p]) for p in people}
for p in people:
    print(f"s{p:02d} bones (cm) {np.round(by_person[p].mean(0) * 100, 1)}  spread {np.round(by_person[p].std(0) * 100, 1)}")
spread = np.mean([by_person[p].std(0) for p in people], 0)


def distance(a, ref):
    return np.sqrt((((a - ref) / spread) ** 2).mean())


for ratio in [1.0, 0.8, 0.6, 0.5, 0.4]:
    right = wrong = undecided = 0
    for r in people:
        for k, mine in profiles.items():
            if k[0] != r:
                continue
            ref = np.mean([w for kk, w in profiles.items() if kk[0] == r and kk != k], 0)
            for o in people:
                if o == r:
                    continue
                for theirs in by_person[o][:OTHERS_PER_PERSON]:
                    dr, do = distance(mine, ref), distance(theirs, ref)
                    if dr < ratio * do:
                        right += 1
                    elif do < ratio * dr:
                        wrong += 1
                    else:
                        undecided += 1
    n = right + wrong + undecided
    print(f"ratio {ratio}: resident picked {right / n:.3f}, the visitor {wrong / n:.3f}, undecided "
          f"{undecided / n:.3f}; precision {right / max(1, right + wrong):.3f}")
