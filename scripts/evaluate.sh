#!/usr/bin/env bash
# Re-creates every report behind EVALUATION.md (about 10 minutes on 2 cores).
# Usage: scripts/evaluate.sh [OUT_DIR]   (default: evaluation/)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-evaluation}
cargo build --release -p carebridge
cb=./target/release/carebridge
mkdir -p "$out"
$cb eval --dataset cad60 --protocol new-person --preset thesis --report "$out/cad60-new-person-thesis"
$cb eval --dataset cad60 --protocol new-person --mirror true --align false --report "$out/cad60-new-person-mirror"
$cb eval --dataset cad60 --protocol new-person --mirror false --align true --report "$out/cad60-new-person-align"
$cb eval --dataset cad60 --protocol new-person --frames-curve 25,50,100,200,300,500 --report "$out/cad60-new-person"
$cb eval --dataset cad60 --protocol new-person --classifier knn:1 --report "$out/cad60-new-person-knn"
$cb eval --dataset cad60 --protocol new-person --classifier forest:100 --report "$out/cad60-new-person-forest"
$cb eval --dataset cad60 --protocol new-person --k dynamic --report "$out/cad60-new-person-dynamic-k"
$cb eval --dataset cad60 --protocol have-seen --report "$out/cad60-have-seen"
$cb eval --dataset cad60 --protocol have-seen --preset thesis --report "$out/cad60-have-seen-thesis"
for k in 3 4 5 6; do for l in 5 8 11; do
  $cb eval --dataset cad60 --protocol new-person --k $k --window $l --report "$out/sweep/cad60-k$k-l$l"
done; done
for j in j7 j11 j15; do
  $cb eval --dataset cad60 --protocol new-person --joints $j --report "$out/sweep/cad60-$j"
done
$cb eval --dataset msr --protocol cross-subject --report "$out/msr-cross-subject"
$cb eval --dataset msr --protocol cross-subject --preset thesis --report "$out/msr-cross-subject-thesis"
for f in independent decision feature; do
  $cb eval --dataset sbu --protocol folds:fold --fusion $f --report "$out/sbu-$f"
done
$cb eval --task posture --dataset msr --report "$out/posture"
