#!/usr/bin/env python3
"""Print the Markdown tables of EVALUATION.md from the report folders that scripts/evaluate.sh
writes (default: evaluation/). Standard library only."""
import json, os, sys

root = sys.argv[1] if len(sys.argv) > 1 else "evaluation"

def load(name):
    p = os.path.join(root, name, "report.json")
    return json.load(open(p)) if os.path.exists(p) else None

def pct(v):
    return f"{100 * v:.1f}"

def row(label, r):
    if r is None:
        return f"| {label} | – | – | – |"
    return f"| {label} | {pct(r['accuracy'])} | {pct(r['macro_precision'])} | {pct(r['macro_recall'])} |"

def head(first="configuration"):
    return f"| {first} | accuracy | macro precision | macro recall |\n|---|---|---|---|"

def command(r):
    return f"`{r['command']}`" if r else "(not run)"

print("## CAD-60 new person, per environment (settings chosen inside each training fold)\n")
r = load("cad60-new-person")
if r:
    print(f"Command: {command(r)}\n")
    print("| environment | accuracy | macro precision | macro recall |\n|---|---|---|---|")
    for g in r["run"]["groups"]:
        s = g["summary"]
        print(f"| {g['name']} | {pct(s['accuracy'])} | {pct(s['macro_precision'])} | {pct(s['macro_recall'])} |")
    print(f"| **mean** | **{pct(r['accuracy'])}** | **{pct(r['macro_precision'])}** | **{pct(r['macro_recall'])}** |\n")
    print("| activity | precision | recall | samples |\n|---|---|---|---|")
    for c in r["run"]["per_class"]:
        print(f"| {c['class']} | {pct(c['precision'])} | {pct(c['recall'])} | {c['support']} |")
    print()
    print("Settings chosen per fold:\n")
    print("| environment | held-out person | chosen |\n|---|---|---|")
    for g in r["run"]["groups"]:
        for f in g["folds"]:
            print(f"| {g['name']} | {f['name']} | {f.get('chosen')} |")
    print()

print("## Headline runs\n")
print(head("dataset / protocol"))
for name, label in [("cad60-new-person", "CAD-60 new person (mean of 5 environments)"),
                    ("cad60-have-seen", "CAD-60 have seen (mean of 5 environments)"),
                    ("msr-cross-subject", "MSRDailyActivity3D cross-subject"),
                    ("sbu-feature", "SBU 5 folds, feature-level fusion")]:
    print(row(label, load(name)))
print()
for name in ["cad60-new-person", "cad60-have-seen", "msr-cross-subject", "sbu-feature"]:
    print(f"- {name}: {command(load(name))}")
print()

print("## The thesis's pipeline as published\n")
print(head("dataset / protocol"))
for name in ["cad60-new-person-thesis", "cad60-have-seen-thesis", "msr-cross-subject-thesis", "sbu-feature-thesis"]:
    print(row(name, load(name)))
print()
for name in ["cad60-new-person-thesis", "cad60-have-seen-thesis", "msr-cross-subject-thesis", "sbu-feature-thesis"]:
    print(f"- {name}: {command(load(name))}")
print()

print("## Ablation on CAD-60 new person (settings fixed)\n")
print(head("change (cumulative)"))
print(row("thesis (K=4, L=11, linear SVM C=1, 15 joints)", load("cad60-new-person-thesis")))
for name, label in [("ablation/1-mirror", "+ mirrored training copies"),
                    ("ablation/2-min-run", "+ key-pose runs < 5 frames absorbed"),
                    ("ablation/3-hand-to-head", "+ hands relative to the head"),
                    ("ablation/4-window-5", "+ L = 5"),
                    ("ablation/5-knn", "+ 1-NN instead of the SVM (= our defaults)"),
                    ("ablation/x-mirror-align", "(thesis + mirror + heading alignment)")]:
    r = load(name)
    print(row(label, r))
print()
for name in ["ablation/1-mirror", "ablation/2-min-run", "ablation/3-hand-to-head", "ablation/4-window-5", "ablation/5-knn", "ablation/x-mirror-align"]:
    print(f"- {name}: {command(load(name))}")
print()

print("## K × L sweep, CAD-60 new person (our defaults otherwise, fixed)\n")
print("macro precision / macro recall, %\n")
print("| K \\ L | 3 | 5 | 8 | 11 |\n|---|---|---|---|---|")
for k in [3, 4, 5, 6]:
    cells = []
    for l in [3, 5, 8, 11]:
        r = load(f"sweep/cad60-k{k}-l{l}")
        cells.append(f"{pct(r['macro_precision'])} / {pct(r['macro_recall'])}" if r else "–")
    print(f"| {k} | " + " | ".join(cells) + " |")
print("\nCommand: `carebridge eval --no-select --dataset cad60 --protocol new-person --k K --window L --report DIR`\n")

print("## Joints, classifiers, dynamic K (CAD-60 new person, our defaults otherwise, fixed)\n")
print(head())
for name, label in [("sweep/cad60-j7", "7 joints"), ("sweep/cad60-j11", "11 joints"), ("sweep/cad60-j15", "15 joints"),
                    ("cad60-new-person-defaults", "1-NN (defaults)"), ("sweep/cad60-svm", "linear SVM, C = 1"),
                    ("sweep/cad60-forest", "random forest, 100 trees"), ("sweep/cad60-dynamic-k", "dynamic K (X-means 2-4, one model per K)")]:
    print(row(label, load(name)))
print()
for name in ["sweep/cad60-j7", "sweep/cad60-svm", "sweep/cad60-forest", "sweep/cad60-dynamic-k"]:
    print(f"- {name}: {command(load(name))}")
print()

print("## Frames needed (thesis ch. 3.2; defaults fixed)\n")
print("Accuracy % on the first N frames of every sample (frames at the models' 30 fps), for our")
print("defaults' K ensemble, a fixed K = 4 and X-means (K = 2..4), and the fewest frames whose")
print("accuracy reaches 90 % of the whole samples' accuracy.\n")
for name in ["cad60-new-person-defaults", "msr-cross-subject-defaults", "sbu-feature-defaults"]:
    r = load(name)
    if not r or not r["frames_needed"]:
        continue
    curves = r["frames_needed"]
    print(f"**{r['dataset']}** ({r['protocol']}): {command(r)}, `evaluation/{name}/frames-needed.svg`\n")
    print("| first N frames | " + " | ".join(c["k"] for c in curves) + " |")
    print("|---|" + "---|" * len(curves))
    for i, p in enumerate(curves[0]["points"]):
        n = p["frames"] if p["frames"] is not None else "whole sequence"
        print(f"| {n} | " + " | ".join(pct(c["points"][i]["summary"]["accuracy"]) for c in curves) + " |")
    reach = []
    for c in curves:
        whole = [q for q in c["points"] if q["frames"] is None][0]["summary"]["accuracy"]
        ok = [q["frames"] for q in c["points"] if q["frames"] is not None and q["summary"]["accuracy"] >= 0.9 * whole]
        reach.append(str(min(ok)) if ok else "not before the whole sequence")
    print("| **90 % of whole** | " + " | ".join(reach) + " |")
    print()

print("## Each change of issue 16 on all three datasets (settings fixed)\n")
print("| change | CAD-60 new person P / R | MSR cross-subject accuracy | SBU accuracy |\n|---|---|---|---|")
def pr(r):
    return f"{pct(r['macro_precision'])} / {pct(r['macro_recall'])}" if r else "–"
def acc(r):
    return pct(r["accuracy"]) if r else "–"
rows = [
    ("our defaults (K = 4, 5, 6 voting; every dataset at 30 fps)", ""),
    ("one vocabulary, K = 4 (the ensemble off)", "one-k"),
    ("+ the motion feature", "motion"),
    ("each dataset at its sensor's own rate", "native-rate"),
    ("the sequence head instead of key poses (`--head sequence`)", "sequence"),
    ("both heads, the sequence head's votes weighing 0.5 (`--head both:0.5`)", "both"),
    ("the Fourier head instead of key poses (`--head fourier`, session 25)", "fourier"),
    ("both heads, the Fourier head's votes weighing 0.5 (`--head both-fourier:0.5`)", "both-fourier"),
    ("the body's parts voting instead of key poses (`--head parts`, session 38)", "parts"),
    ("the parts with tilted and cut training copies (`--head parts --tilt-cut-copies true`, session 39)", "parts-copies"),
]
base = {"cad60": load("cad60-new-person-defaults"), "msr": load("msr-cross-subject-defaults"), "sbu": load("sbu-feature-defaults")}
for label, v in rows:
    got = {d: (base[d] if not v else load(f"across/{d}-{v}")) for d in base}
    print(f"| {label} | {pr(got['cad60'])} | {acc(got['msr'])} | {acc(got['sbu'])} |")
print()

print("## One sensor's model on another's recordings\n")
print("| trained on | tested on | accuracy | macro precision | macro recall |\n|---|---|---|---|---|")
for label, tested, name in [
    ("CAD-60 (all 4 persons)", "MSRDailyActivity3D (all 10 persons), skeletons converted", "cross/cad60-to-msr"),
    ("MSRDailyActivity3D, odd persons", "MSRDailyActivity3D, even persons", "cross/msr-in-dataset"),
    ("MSRDailyActivity3D (all 10 persons)", "CAD-60 (all 4 persons), skeletons converted", "cross/msr-to-cad60"),
    ("CAD-60, 3 persons", "CAD-60, the 4th (leave one person out)", "cross/cad60-in-dataset"),
] + [
    (f"{trained}, {name} head", tested, f"cross/{report}-{head}")
    for head, name in [("sequence", "sequence"), ("fourier", "Fourier")]
    for trained, tested, report in [
        ("CAD-60 (all 4 persons)", "MSRDailyActivity3D, skeletons converted", "cad60-to-msr"),
        ("MSRDailyActivity3D, odd persons", "MSRDailyActivity3D, even persons", "msr-in-dataset"),
        ("MSRDailyActivity3D (all 10 persons)", "CAD-60, skeletons converted", "msr-to-cad60"),
        ("CAD-60, 3 persons", "CAD-60, the 4th", "cad60-in-dataset"),
    ]
]:
    r = load(name)
    if r:
        print(f"| {label} | {tested} | {pct(r['accuracy'])} | {pct(r['macro_precision'])} | {pct(r['macro_recall'])} |")
print()

print("## SBU: the three fusion schemes (settings fixed)\n")
print(head("scheme"))
for f in ["independent", "decision", "feature"]:
    print(row(f, load(f"sbu-{f}-fixed")))
print()
for f in ["independent", "decision", "feature"]:
    print(f"- {f}: {command(load(f'sbu-{f}-fixed'))}")
print()

p = os.path.join(root, "posture", "report.md")
if os.path.exists(p):
    print("## Posture net\n")
    print("".join(open(p).readlines()[2:]))
