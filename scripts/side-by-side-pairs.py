#!/usr/bin/env python3
"""Write six recordings of two CAD-60 people who are not interacting, in the generic dataset
format (DESIGN.md §6): two different persons' recordings played together, the second moved
DX millimetres along the camera's x axis, each as recorded otherwise (facing the camera, its own
depth and height). Used to see what the interaction lane answers to people each doing their
own thing (EVALUATION.md, "Two people who are not interacting"):

    scripts/side-by-side-pairs.py /tmp/pairs
    carebridge demo --data ../shared/data        # then, with the token it prints:
    carebridge robot replay --token TOKEN --dataset generic:/tmp/pairs --recording pair1

Usage: scripts/side-by-side-pairs.py OUT_DIR [DATA_DIR]   (DATA_DIR: default ../shared/data)
Standard library only.
"""
import lzma
import os
import sys

out = sys.argv[1]
data = sys.argv[2] if len(sys.argv) > 2 else os.path.join(
    os.path.dirname(__file__), "..", "..", "shared", "data")
root = os.path.join(data, "CAD-60")

# (person, activity, other person, activity, x offset of the second, mm)
PAIRS = [
    ("data1", "talking on the phone", "data2", "drinking water", 1200),
    ("data2", "talking on couch", "data3", "relaxing on couch", 1000),
    ("data3", "working on computer", "data4", "writing on whiteboard", 1500),
    ("data4", "cooking (chopping)", "data1", "cooking (stirring)", 900),
    ("data1", "brushing teeth", "data3", "rinsing mouth with water", 800),
    ("data2", "still", "data4", "random", 1300),
]
MAX_FRAMES = 900  # 30 s at 30 fps


def labels(person):
    """Recording id -> activity, from the person's activityLabel.txt."""
    out = {}
    for line in open(os.path.join(root, person, "activityLabel.txt")):
        parts = line.strip().rstrip(",").split(",")
        if len(parts) >= 2:
            out[parts[0]] = parts[1]
    return out


def frames(person, rid):
    """Per frame, the 15 joints' x, y, z, confidence (CAD-60's SOURCE.md gives the layout)."""
    rows = []
    for line in lzma.open(os.path.join(root, person, f"{rid}.txt.xz"), "rt"):
        if line.startswith("END"):
            break
        v = [float(x) for x in line.strip().rstrip(",").split(",")]
        joints = [v[1 + 14 * j + 10:1 + 14 * j + 14] for j in range(11)]
        joints += [v[155 + 4 * j:155 + 4 * j + 4] for j in range(4)]
        rows.append(joints)
    return rows


os.makedirs(out, exist_ok=True)
with open(os.path.join(out, "dataset.toml"), "w") as f:
    f.write('name = "two people, no interaction"\nskeleton_model = "nite15"\n'
            'units = "mm"\nfps = 30\nbodies = 2\n')
with open(os.path.join(out, "index.csv"), "w") as index:
    index.write("file,label,subject\n")
    for n, (pa, la, pb, lb, dx) in enumerate(PAIRS):
        fa = frames(pa, next(k for k, v in labels(pa).items() if v == la))
        fb = frames(pb, next(k for k, v in labels(pb).items() if v == lb))
        count = min(len(fa), len(fb), MAX_FRAMES)
        name = f"pair{n}.csv"
        with open(os.path.join(out, name), "w") as f:
            f.write("frame,t,body," + ",".join(
                f"j{j}_{c}" for j in range(15) for c in "xyzc") + "\n")
            for k in range(count):
                for body, joints, offset in ((1, fa[k], 0.0), (2, fb[k], dx)):
                    values = []
                    for x, y, z, c in joints:
                        values += [x + offset, y, z, c]
                    f.write(f"{k},{k / 30:.4f},{body}," +
                            ",".join(f"{v:.1f}" for v in values) + "\n")
        index.write(f"{name},{la} + {lb},{n}\n")
        print(f"{name}: {la} ({pa}) + {lb} ({pb}), {dx} mm along x, {count} frames")
