#!/bin/bash
# Second batch: compile CPU time and distinct kernels recorded; XLA option variants.
cd "$(dirname "$0")"
PY=../../.venv/bin/python
: > results2.jsonl
run() {
  name=$1; shift
  echo "== $name  $(uptime)" >&2
  $PY measure.py "$@" --out out/$name.npz 2>/dev/null | grep '^{' | sed "s/^{/{\"name\": \"$name\", \"uptime\": \"$(uptime | sed 's/.*load/load/')\", /" >> results2.jsonl
}
FE='{"xla_cpu_use_fusion_emitters": false}'
YNN='{"xla_cpu_experimental_ynn_fusion_type": "LIBRARY_FUSION_TYPE_ELTWISE"}'
run b2_base_off      --variant base --fusion off
run b2_wide_einsum_off --variant wide --mm einsum --fusion off
run b2_base_off_fe   --variant base --fusion off --xla "$FE"
run b2_base_off_ynn  --variant base --fusion off --xla "$YNN"
run b2_wide_off      --variant wide --fusion off
run b2_noik_off      --variant wide --core none --fusion off
run b2_wide_scanfori_on --variant wide --fk scan --chol fori --fusion on
run b2_base_off2     --variant base --fusion off
run b2_base_off_fe2  --variant base --fusion off --xla "$FE"
run b2_base_on       --variant base --fusion on
run b2_noik_off_fe   --variant wide --core none --fusion off --xla "$FE"
$PY compare.py out/base_off.npz $(ls out/b2_*.npz) > compare2.txt
