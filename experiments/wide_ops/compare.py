"""Max |q diff| (and rho / flag agreement) of variant outputs against the baseline's:
python compare.py out/base.npz out/wide.npz ..."""
import sys

import numpy as np

b = np.load(sys.argv[1])
for f in sys.argv[2:]:
    v = np.load(f)
    if v["q"].shape != b["q"].shape:
        continue
    dq = np.abs(v["q"] - b["q"])
    wrap = np.abs(dq - 2 * np.pi) < 1e-6  # the same angle wrapped the other way
    dq = np.where(wrap, np.abs(dq - 2 * np.pi), dq)
    per_design = dq.reshape(dq.shape[0], -1).max(1)
    print(f"{f}: max|dq| {dq.max():.3e}  designs with max|dq|>1e-12: {(per_design > 1e-12).sum()}"
          f"/{dq.shape[0]}  (>1e-9: {(per_design > 1e-9).sum()})  max|drho| "
          f"{np.abs(v['rho'] - b['rho']).max():.3e}  flags equal: {(v['flags'] == b['flags']).all()}")
