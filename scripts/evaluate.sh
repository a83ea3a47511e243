#!/usr/bin/env bash
# Re-creates every report behind EVALUATION.md (BENCHMARKS.md, "Where an evaluation's time goes",
# says how long on 2 cores).
# Usage: scripts/evaluate.sh [OUT_DIR]   (default: evaluation/)
# Runs without --no-select choose their settings by an inner cross-validation inside each
# training fold (the headline figures); --no-select runs use the settings given (ablations,
# sweeps, comparisons).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-evaluation}
cargo build --release -p carebridge
bin=./target/release/carebridge
# each dataset decoded once for the whole series, then read from there (datasets::cache; a
# rebuild or a changed file reads it afresh, and the figures are the same without it)
export CAREBRIDGE_DATASET_CACHE=${CAREBRIDGE_DATASET_CACHE:-target/dataset-cache}
# every command's wall time, printed after it (BENCHMARKS.md, "Where an evaluation's time goes")
timed() {
  local start=$SECONDS
  "$bin" "$@"
  echo "evaluate.sh: $((SECONDS - start)) s: carebridge $*" >&2
}
cb=timed
mkdir -p "$out/ablation" "$out/sweep" "$out/across" "$out/cross" "$out/strangers"
# headline: CAD-60 new person and have seen, MSR cross-subject, SBU feature-level
$cb eval --dataset cad60 --protocol new-person --report "$out/cad60-new-person"
$cb eval --dataset cad60 --protocol have-seen --report "$out/cad60-have-seen"
$cb eval --dataset msr --protocol cross-subject --report "$out/msr-cross-subject"
$cb eval --dataset sbu --protocol folds:fold --fusion feature --report "$out/sbu-feature"
# the thesis's pipeline as published
$cb eval --no-select --preset thesis --dataset cad60 --protocol new-person --report "$out/cad60-new-person-thesis"
$cb eval --no-select --preset thesis --dataset cad60 --protocol have-seen --report "$out/cad60-have-seen-thesis"
$cb eval --no-select --preset thesis --dataset msr --protocol cross-subject --report "$out/msr-cross-subject-thesis"
$cb eval --no-select --preset thesis --dataset sbu --protocol folds:fold --fusion feature --report "$out/sbu-feature-thesis"
# what each change adds on CAD-60 new person (settings fixed, cumulative)
T="--no-select --preset thesis --dataset cad60 --protocol new-person"
$cb eval $T --mirror true --report "$out/ablation/1-mirror"
$cb eval $T --mirror true --min-run 5 --report "$out/ablation/2-min-run"
$cb eval $T --mirror true --min-run 5 --hand-to-head true --report "$out/ablation/3-hand-to-head"
$cb eval $T --mirror true --min-run 5 --hand-to-head true --window 5 --report "$out/ablation/4-window-5"
$cb eval $T --mirror true --min-run 5 --hand-to-head true --window 5 --classifier knn:1 --report "$out/ablation/5-knn"
$cb eval $T --mirror true --align true --report "$out/ablation/x-mirror-align"
# our defaults, fixed, with the frames-needed curves (fixed K and dynamic K) of every dataset
$cb eval --no-select --dataset cad60 --protocol new-person --frames-curve 25,50,100,200,300,500,800 --report "$out/cad60-new-person-defaults"
$cb eval --no-select --dataset msr --protocol cross-subject --frames-curve 10,20,40,60,100,150,200,300 --report "$out/msr-cross-subject-defaults"
$cb eval --no-select --dataset sbu --protocol folds:fold --fusion feature --frames-curve 10,20,30,40,50,60 --report "$out/sbu-feature-defaults"
# the shipped models' settings (one vocabulary, K = 4; README.md): their model files' metrics
$cb eval --no-select --dataset cad60 --protocol new-person --k 4 --report "$out/shipped-activity"
$cb eval --no-select --dataset sbu --protocol folds:fold --fusion feature --k 4 --strangers msr,cad60 --open-set segments:45 --report "$out/shipped-interaction"
# each change of issue 16 off (the motion feature, which the defaults leave off: on) on all three
# datasets, settings fixed, our defaults otherwise (the defaults themselves: the frames-needed runs)
for d in "cad60 --protocol new-person" "msr --protocol cross-subject" "sbu --protocol folds:fold --fusion feature"; do
  name=${d%% *}
  $cb eval --no-select --dataset $d --k 4 --report "$out/across/$name-one-k"
  $cb eval --no-select --dataset $d --motion true --report "$out/across/$name-motion"
  $cb eval --no-select --dataset $d --native-rate --report "$out/across/$name-native-rate"
  $cb eval --no-select --dataset $d --head sequence --report "$out/across/$name-sequence"
  $cb eval --no-select --dataset $d --head both:0.5 --report "$out/across/$name-both"
  $cb eval --no-select --dataset $d --head fourier --report "$out/across/$name-fourier"
  $cb eval --no-select --dataset $d --head both-fourier:0.5 --report "$out/across/$name-both-fourier"
  $cb eval --no-select --dataset $d --head parts --report "$out/across/$name-parts"
  # SBU's run with the copies takes 4 to 7 minutes alone (its two persons train on twenty views
  # of each sample): it is run by hand, the command in its committed report
  # (evaluation/across/sbu-parts-copies)
  [ "$name" = sbu ] || $cb eval --no-select --dataset $d --head parts --tilt-cut-copies true --report "$out/across/$name-parts-copies"
done
# two people who are not interacting (a `no interaction` class of pairs made from single-person
# daily activities, each fold's pairs of people no other fold has), and with UTD-MHAD's gestures
# among them; and the check that approaching and departing need the persons to close or part, off
S="--no-select --dataset sbu --protocol folds:fold --fusion feature"
$cb eval $S --strangers msr,cad60 --report "$out/strangers/sbu"
$cb eval $S --strangers msr,cad60,utd --report "$out/strangers/sbu-with-utd"
$cb eval $S --pair-motion false --report "$out/across/sbu-no-pair-motion"
$cb eval $S --head fourier --pair-motion false --report "$out/across/sbu-fourier-no-pair-motion"
# one sensor's model on another's recordings: CAD-60 (15 NiTE joints) and MSRDailyActivity3D
# (20 Kinect v1 joints) share three activities; each trains on all of its own recordings of
# them and answers the other's through the skeleton conversion, beside training in-dataset
C="drinking water=drink,talking on the phone=phone,working on computer=computer"
M="drink=drink,call cellphone=phone,use laptop=computer"
$cb train --dataset cad60 --relabel "$C" --out "$out/cross/cad60-shared.json"
$cb train --dataset msr --relabel "$M" --out "$out/cross/msr-shared.json"
$cb eval --dataset msr --relabel "$M" --model "$out/cross/cad60-shared.json" --report "$out/cross/cad60-to-msr"
$cb eval --dataset cad60 --relabel "$C" --model "$out/cross/msr-shared.json" --report "$out/cross/msr-to-cad60"
$cb eval --no-select --dataset msr --protocol cross-subject --relabel "$M" --report "$out/cross/msr-in-dataset"
$cb eval --no-select --dataset cad60 --protocol new-person --group none --relabel "$C" --report "$out/cross/cad60-in-dataset"
# the same with each sequence head
for h in sequence fourier; do
  $cb train --dataset cad60 --head $h --relabel "$C" --out "$out/cross/cad60-shared-$h.json"
  $cb train --dataset msr --head $h --relabel "$M" --out "$out/cross/msr-shared-$h.json"
  $cb eval --dataset msr --relabel "$M" --model "$out/cross/cad60-shared-$h.json" --report "$out/cross/cad60-to-msr-$h"
  $cb eval --dataset cad60 --relabel "$C" --model "$out/cross/msr-shared-$h.json" --report "$out/cross/msr-to-cad60-$h"
  $cb eval --no-select --head $h --dataset msr --protocol cross-subject --relabel "$M" --report "$out/cross/msr-in-dataset-$h"
  $cb eval --no-select --head $h --dataset cad60 --protocol new-person --group none --relabel "$C" --report "$out/cross/cad60-in-dataset-$h"
done
# classifiers and dynamic K, with our defaults otherwise
$cb eval --no-select --dataset cad60 --protocol new-person --classifier svm --report "$out/sweep/cad60-svm"
$cb eval --no-select --dataset cad60 --protocol new-person --classifier forest:100 --report "$out/sweep/cad60-forest"
$cb eval --no-select --dataset cad60 --protocol new-person --k dynamic --report "$out/sweep/cad60-dynamic-k"
# K × L and the joint configurations
for k in 3 4 5 6; do for l in 3 5 8 11; do
  $cb eval --no-select --dataset cad60 --protocol new-person --k $k --window $l --report "$out/sweep/cad60-k$k-l$l"
done; done
for j in j7 j11 j15; do
  $cb eval --no-select --dataset cad60 --protocol new-person --joints $j --report "$out/sweep/cad60-$j"
done
# SBU: the three fusion schemes, settings fixed
for f in independent decision feature; do
  $cb eval --no-select --dataset sbu --protocol folds:fold --fusion $f --report "$out/sbu-$f-fixed"
done
$cb eval --task posture --dataset msr --report "$out/posture"
$cb eval --task falls --dataset all --report "$out/falls"
$cb eval --task open-set --dataset cad60 --no-select --open-set segments:120 --report "$out/cad60-open-set-fixed"
$cb eval --task open-set --dataset cad60 --open-set segments:120 --report "$out/cad60-open-set"
# issue 17: skeleton and wearable on UTD-MHAD, and the room on CAD-60 pooled
$cb eval --task multimodal --dataset utd --report "$out/multimodal/utd-cross-subject"
$cb eval --task multimodal --dataset utd --train-on with-live-windows --report "$out/multimodal/utd-cross-subject-live-windows"
$cb eval --task location --dataset cad60 --report "$out/multimodal/cad60-location"
$cb eval --task location --dataset cad60 --k 4 --open-set segments:120 --report "$out/multimodal/cad60-location-shipped"
