#!/usr/bin/env bash
# The Pareto study: the four paper robots at tilts 0 and 30, 100 x 30 (3100 evaluations), Ts
# 0.01: energy vs moving mass with the default anchored strategy (a PSO on the energy, then
# NSGA-II from what it found) and, beside it, NSGA-II alone from uniform designs; energy vs
# largest actuator force with generation 0 holding the single-objective study's valid best
# designs (--seed-from).  Resumable.  Usage: studies/run_pareto.sh [CODE_DIR]
set -u
S="$(cd "$(dirname "$0")" && pwd)"
PY="${PY:-$S/../.venv/bin/python}"
cd "${1:-$S/..}"
COMMON="--robots I II III IV --tilts 0 30 --optimiser nsga2 --particles 100 --generations 30"
$PY -m experiments.pareto $COMMON --objectives energy mass --out $S/pareto/energy_mass
$PY -m experiments.pareto $COMMON --objectives energy mass --strategy plain \
    --out $S/pareto/energy_mass_plain
$PY -m experiments.pareto $COMMON --objectives energy actuator_force --strategy plain \
    --seed-from $S/paper_tilt_sweep/parts/tilt_0_30 --out $S/pareto/energy_actuator_force_seeded
# two more seeds of the anchored energy-mass study (seed 0 is energy_mass): the spread of one
# cell's front against the spread of the single-objective runs
for s in 1 2; do
    $PY -m experiments.pareto $COMMON --objectives energy mass --seed $s \
        --out $S/pareto/energy_mass_seeds/seed$s
done
