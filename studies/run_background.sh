#!/usr/bin/env bash
# The long studies, resumable: rerun this script and finished runs are skipped.
#   lane A: the paper's study (#27), tilts 0 and 30 first (they double as the 'pso' column of
#           the optimiser study), then the other tilts; merged with `--merge-from` when done.
#   lane B: the optimiser robustness study (#30): evosax global-best PSO and CMA-ES at 0 and 30.
#   lane C: the restart strategy of #30 (4 swarms of 100 per run) on the cells not yet run
#           with it: the four robots at tilt 0, robot III at tilt 30.
#   lane D2: the same for robot IV at 75 and 90 deg (0 of 10 valid with 100 x 30).
#   lane R: gradient refinement (#27, 20 steps) of every valid run of the paper study, the
#           parts as committed now (rerun after a part grows: refined runs are skipped).
#           Reads the parts through relative paths (their names are part of the refined
#           study's settings), so CODE_DIR must hold the current parts: this checkout.
#           The refined parts live beside parts/ (not in it: readers take every
#           parts/*/results.csv as a part of the study).
#   lane E0: lane E's second half alone (the robots at tilt 0).
#   lane F: lane E for robot IV (the cells seeding left above 10 %), seeded from the complete
#           merged study instead (robot IV at its seven other tilts); CODE_DIR: a checkout
#           holding the merged study (d23c291 or later).
#   lane D: a larger budget (#27) for the cells with the fewest valid runs: robot II at 90 and
#           75 deg (2 and 3 of 10 valid with PSO 100 x 30) with one swarm of 400 x 50.
#   lane E: the seeding strategy of #30: each run's swarm starts from the valid best designs
#           of the same robot found at the other tilts of the paper study (at most half the
#           swarm), read from CODE_DIR's committed copy of the study (fixed while it grows).
#           No persistent cache, hence no background compiles of the other robots' programs:
#           holding all four robots' programs took 6 GB, more than a lane can have beside others.
# Usage: studies/run_background.sh A|B|C|D|D2|E|E0|F|R [CODE_DIR]
#   CODE_DIR: a checkout to run the code from (default: this one), so that a study keeps
#   running one fixed version of the code while the working tree changes; the results go
#   to this checkout's studies/.
set -u
# The whole script is one compound command, parsed before it runs: editing this file while a
# lane runs does not change what that lane does next.
{
# A process started with setsid has a scheduler autogroup of its own, where nice does not
# lower its share against other sessions: lower the group's weight too, so that tests and
# benchmarks in other sessions get the cores first.
echo 19 > /proc/self/autogroup 2>/dev/null || true
S="$(cd "$(dirname "$0")" && pwd)"
CODE="${2:-$S/..}"
PY="${PY:-$S/../.venv/bin/python}"
cd "$CODE"
case "$1" in
A)
  $PY -m experiments.tilt_sweep --angles 0 30 --out $S/paper_tilt_sweep/parts/tilt_0_30 --no-figures
  $PY -m experiments.tilt_sweep --angles 10 20 45 60 75 90 --out $S/paper_tilt_sweep/parts/tilt_rest --no-figures
  ;;
B)
  for m in gbest_pso cmaes; do
    $PY -m experiments.tilt_sweep --angles 0 30 --optimiser $m --out $S/optimiser_robustness/$m --no-figures
  done
  ;;
C)
  $PY -m experiments.tilt_sweep --robots I II III IV --angles 0 --swarms 4 --repetitions 5 --out $S/optimiser_robustness/pso_4_swarms_0 --no-figures
  $PY -m experiments.tilt_sweep --robots III --angles 30 --swarms 4 --repetitions 5 --out $S/optimiser_robustness/pso_4_swarms_III30 --no-figures
  ;;
D)
  $PY -m experiments.tilt_sweep --robots II --angles 75 90 --particles 400 --generations 50 --repetitions 5 --out $S/paper_tilt_sweep/larger_budget_II --no-figures
  ;;
D2)
  $PY -m experiments.tilt_sweep --robots IV --angles 75 90 --particles 400 --generations 50 --repetitions 5 --out $S/paper_tilt_sweep/larger_budget_IV --no-figures
  ;;
R)
  $PY -m experiments.refine_study studies/paper_tilt_sweep/parts/tilt_0_30 --steps 20 --out $S/optimiser_robustness/pso_refined
  $PY -m experiments.refine_study studies/paper_tilt_sweep/parts/tilt_rest --steps 20 --out $S/paper_tilt_sweep/refined/tilt_rest
  ;;
E)
  $PY -m experiments.tilt_sweep --robots I II IV III --angles 30 --seed-from studies/paper_tilt_sweep/parts/tilt_0_30 studies/paper_tilt_sweep/parts/tilt_rest --seed-other-tilts --out $S/optimiser_robustness/pso_seeded_30 --no-figures --cache-dir ''
  ;;&
E|E0)
  $PY -m experiments.tilt_sweep --robots I II IV III --angles 0 --seed-from studies/paper_tilt_sweep/parts/tilt_0_30 studies/paper_tilt_sweep/parts/tilt_rest --seed-other-tilts --out $S/optimiser_robustness/pso_seeded_0 --no-figures --cache-dir ''
  ;;
F)
  $PY -m experiments.tilt_sweep --robots IV --angles 30 0 --seed-from studies/paper_tilt_sweep --seed-other-tilts --out $S/optimiser_robustness/pso_seeded_full_IV --no-figures --cache-dir ''
  ;;
esac
exit
}
