#!/usr/bin/env bash
# The Pareto study (#24): the four paper robots at tilts 0 and 30, NSGA-II 100 x 30, Ts 0.01,
# energy vs moving mass and energy vs largest actuator force.  Resumable.
set -u
S="$(cd "$(dirname "$0")" && pwd)"
PY="${PY:-$S/../.venv/bin/python}"
cd "${1:-$S/..}"
for obj in mass actuator_force; do
  $PY -m experiments.pareto --robots I II III IV --tilts 0 30 --objectives energy $obj \
      --optimiser nsga2 --particles 100 --generations 30 --out $S/pareto/energy_$obj
done
