#!/bin/bash
# All variants of the corner-IK stage, P=100, each in a fresh process, alternating base and
# variants; one JSON line per run (with the host's 1-minute load) into results.jsonl.
cd "$(dirname "$0")"
PY=../../.venv/bin/python
mkdir -p out
: > results.jsonl
run() {  # name args...
  name=$1; shift
  echo "== $name  $(uptime)" >&2
  $PY measure.py "$@" --out out/$name.npz 2>/dev/null | grep '^{' | sed "s/^{/{\"name\": \"$name\", \"uptime\": \"$(uptime | sed 's/.*load/load/')\", /" >> results.jsonl
}
run base_off   --variant base --fusion off
run wide_off   --variant wide --fusion off
run noik_off   --variant wide --core none --fusion off
run base_on    --variant base --fusion on
run wide_on    --variant wide --fusion on
run wide_scan_off  --variant wide --fk scan --fusion off
run wide_fori_off  --variant wide --chol fori --fusion off
run wide_einsum_off --variant wide --mm einsum --fusion off
run wide_scanfori_on --variant wide --fk scan --chol fori --fusion on
run base_off2  --variant base --fusion off
run wide_off2  --variant wide --fusion off
run noik_off2  --variant wide --core none --fusion off
$PY compare.py out/base_off.npz $(ls out/*.npz | grep -v "/t_") > compare.txt
