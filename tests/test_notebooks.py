"""Every notebook in notebooks/ runs top to bottom without an error.

The notebooks run in smoke mode (``PKMJAX_NOTEBOOK_SMOKE=1``: their settings cells shrink the
trajectories, swarms and generations) with the notebooks/ directory as working directory, as when
opened in Jupyter.  The kernel is this interpreter (a temporary kernelspec), so the notebooks see
the same installation of pkmjax as the tests.  A new notebook is picked up by the glob.

JAX compilation dominates the run time (a minute or two per notebook on a small CPU); the limit per
notebook is ``PKMJAX_NOTEBOOK_TIMEOUT`` seconds (default 1200).  The kernels use the persistent
compilation cache that conftest.py configures for the tests (``PKMJAX_TEST_CACHE=''`` disables it),
so a notebook loads the programs an earlier notebook or test run compiled with the same shapes.
"""
import json
import os
import sys
import time
from pathlib import Path

import jax
import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
TIMEOUT = int(os.environ.get("PKMJAX_NOTEBOOK_TIMEOUT", "1200"))
KERNEL = "pkmjax-notebook-test"


@pytest.fixture(scope="module")
def kernel_path(tmp_path_factory):
    """A kernelspec that starts this interpreter (and not whatever "python3" is installed)."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "pkmjax test", "language": "python"}))
    return str(root)


def test_notebooks_found():
    assert NOTEBOOKS, f"no notebooks in {NOTEBOOK_DIR}"


@pytest.mark.timeout(TIMEOUT + 120)  # backstop; the deadline below ends the kernel cleanly first
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path, kernel_path, monkeypatch):
    monkeypatch.setenv("PKMJAX_NOTEBOOK_SMOKE", "1")
    monkeypatch.setenv("JUPYTER_PATH", kernel_path)
    monkeypatch.setenv("PYDEVD_DISABLE_FILE_VALIDATION", "1")  # quiet debugger warning
    cache = jax.config.jax_compilation_cache_dir  # set by conftest.py unless disabled
    if cache:
        monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", cache)
        monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
                           str(jax.config.jax_persistent_cache_min_compile_time_secs))
    nb = nbformat.read(path, as_version=4)
    t0 = time.monotonic()
    deadline = t0 + TIMEOUT
    # every cell may use what is left of the notebook's time; on expiry nbclient raises
    # CellTimeoutError and shuts the kernel down
    client = nbclient.NotebookClient(
        nb, timeout=TIMEOUT, kernel_name=KERNEL,
        timeout_func=lambda cell: max(1, int(deadline - time.monotonic())),
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}})
    client.execute()  # raises CellExecutionError (with the cell's traceback) on any error
    print(f"{path.name}: smoke run {time.monotonic() - t0:.1f} s")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
