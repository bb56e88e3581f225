#!/bin/bash
# Third batch: the distinct-kernel check (pad.py) alternated with the baseline.
cd "$(dirname "$0")"
PY=../../.venv/bin/python
: > results3.jsonl
run() {
  name=$1; shift
  echo "== $name  $(uptime)" >&2
  $PY measure.py "$@" --out out/$name.npz 2>/dev/null | grep '^{' | sed "s/^{/{\"name\": \"$name\", \"uptime\": \"$(uptime | sed 's/.*load/load/')\", /" >> results3.jsonl
}
run b3_base_off  --variant base --fusion off
run b3_pad_off   --variant pad --fusion off
run b3_base_off2 --variant base --fusion off
run b3_pad_off2  --variant pad --fusion off
$PY compare.py out/b3_base_off.npz $(ls out/b3_*.npz) > compare3.txt
