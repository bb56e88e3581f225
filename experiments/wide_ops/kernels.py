"""Kernels of a compiled XLA CPU program (its optimised HLO text): all, and distinct ones.

With fusion off every HLO operation becomes its own kernel (a ``wrapped_<op>_computation``
or, fusion on, a ``fused_computation``).  Two kernels count as the same when their
computations are equal up to instruction names and metadata (same operation, shapes,
layouts, slice bounds, broadcast dimensions...)."""
import re


def kernel_counts(txt: str):
    comps = re.findall(r"^(%?[\w.\-]+) \(([^)]*)\) -> ([^{]*) \{\n(.*?)\n\}", txt, re.S | re.M)
    sigs, n = set(), 0
    for name, params, ret, body in comps:
        if "wrapped" not in name and "fused" not in name:
            continue
        n += 1
        b = re.sub(r"%[\w.\-]+", "%x", body)
        b = re.sub(r", metadata=\{[^}]*\}", "", b)
        sigs.add((re.sub(r"[\w.\-]+:", "", params), ret, b))
    return n, len(sigs)
