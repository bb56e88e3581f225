#!/usr/bin/env bash
# Cross-section design (#29): the paper's four robots at tilt 0 and 30, one repetition at
# the paper's budget (PSO 100 x 30, Ts 0.01), with nested and joint cross-sections (one
# tube class for all links); the fixed-tube column is the paper study's repetition 0
# (studies/paper_tilt_sweep/parts/tilt_0_30, same seeds).  Resumable.
set -u
S="$(cd "$(dirname "$0")" && pwd)"
PY="${PY:-$S/../../.venv/bin/python}"
cd "$S/../.."
for mode in nested joint; do
  $PY -m experiments.tilt_sweep --angles 0 30 --repetitions 1 --sections $mode \
      --out $S/$mode --no-figures
done
