"""MSRDailyActivity3D written in the generic format as an exporter would, with tracker blinks.

Session 33's measurement of joints without a position. Every recording of
../shared/data/MSRDailyActivity3D is written to OUT (dataset.toml, index.csv, one CSV a
recording) without the reader's repair: a joint the Kinect did not place keeps the z = 0 it was
recorded with (confidence 0), and a frame of NaN is written as NaN. With `--blink JOINTS`, each
recording also loses those joints (Kinect v1 indices, comma-separated; 3 is the head) for
`--frames N` consecutive frames at one place drawn with `--seed`: written as 0,0,0,0, which is
how the Kinect SDKs and many drivers send a joint they lost. Then

    python3 scripts/msr-as-exported.py /tmp/msr-blinks --blink 3 --frames 2 --seed 2
    carebridge eval --task falls --dataset generic:/tmp/msr-blinks --report /tmp/msr-blinks-report

counts the false fall warnings that the blinks cause (EVALUATION.md, "Joints without a
position"). With `--keep-every 2` only every other frame is written, each with its true `t`,
while dataset.toml keeps 30 fps: a tracker that slowed down (EVALUATION.md, "A recording's own
clock"). With `--tilt DEG` every joint is seen by a camera pitched DEG further down than the
recording's, and nobody levelled its frame: a robot that sends its camera's frame as if it were
gravity-aligned (EVALUATION.md, "A camera that is not levelled"). Needs only the Python
standard library.
"""
import argparse
import glob
import lzma
import math
import os
import random

SRC = os.path.join(os.path.dirname(__file__), "../../shared/data/MSRDailyActivity3D/skeleton_proj")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--blink", default="", help="joints lost in each recording, e.g. 3 (the head)")
    ap.add_argument("--frames", type=int, default=2, help="consecutive frames each blink lasts")
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--keep-every", type=int, default=1,
                    help="keep every Nth frame only, with its true t (2: a 30 fps tracker "
                         "slowed to 15 in poor light; dataset.toml still says 30)")
    ap.add_argument("--tilt", type=float, default=0.0,
                    help="degrees the camera is pitched further down, its frame not levelled")
    args = ap.parse_args()
    sin, cos = math.sin(math.radians(args.tilt)), math.cos(math.radians(args.tilt))
    blink = [int(j) for j in args.blink.split(",") if j]
    rng = random.Random(args.seed)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "dataset.toml"), "w") as f:
        f.write('name = "msr-as-exported"\nskeleton_model = "kinect_v1_20"\n'
                'units = "m"\nfps = 30.0\nbodies = 1\n')
    index = ["file,label,subject"]
    unplaced = 0
    files = sorted(glob.glob(os.path.join(SRC, "*_skeleton_proj.txt.xz")))
    for n, path in enumerate(files):
        name = os.path.basename(path).replace("_skeleton_proj.txt.xz", "")
        frames = {}
        for line in lzma.open(path, "rt"):
            f = line.split()
            if len(f) == 5:
                frames.setdefault(int(f[0]), {})[int(f[1])] = f[2:]
        count = len(frames)
        start = rng.randrange(30, max(31, count - 10))
        rows = ["frame,t,body," + ",".join(f"j{j}_x,j{j}_y,j{j}_z,j{j}_c" for j in range(20))]
        for i, number in enumerate(sorted(frames)):
            values = []
            for j in range(20):
                x, y, z = frames[number][j + 1]
                if blink and j in blink and start <= i < start + args.frames:
                    x, y, z = "0", "0", "0"
                placed = z not in ("0", "0.000", "NaN") and "NaN" not in (x, y)
                unplaced += not placed
                if placed and args.tilt:
                    # the camera's up and forward axes in the level frame: (0, cos, sin) and
                    # (0, -sin, cos); a joint's coordinates along them
                    fy, fz = float(y), float(z)
                    y, z = f"{fy * cos + fz * sin:.5f}", f"{-fy * sin + fz * cos:.5f}"
                values += [x, y, z, "1" if placed else "0"]
            if i % args.keep_every == 0:
                rows.append(f"{i},{i / 30:.4f},0," + ",".join(values))
        with open(os.path.join(args.out, name + ".csv"), "w") as f:
            f.write("\n".join(rows) + "\n")
        index.append(f"{name}.csv,{name[:3]},{name[4:7]}")
        if (n + 1) % 80 == 0:
            print(f"{n + 1}/{len(files)} recordings written", flush=True)
    with open(os.path.join(args.out, "index.csv"), "w") as f:
        f.write("\n".join(index) + "\n")
    print(f"{len(files)} recordings in {args.out}; {unplaced} joints without a position")


if __name__ == "__main__":
    main()
