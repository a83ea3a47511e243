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

print("## Frames needed (CAD-60 new person, defaults fixed)\n")
r = load("cad60-new-person-defaults")
if r:
    print(f"Command: {command(r)}\n")
    print("| first N frames | accuracy | macro precision | macro recall |\n|---|---|---|---|")
    for p in r["frames_needed"]:
        s = p["summary"]
        n = p["frames"] if p["frames"] is not None else "whole sequence"
        print(f"| {n} | {pct(s['accuracy'])} | {pct(s['macro_precision'])} | {pct(s['macro_recall'])} |")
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
