"""Exported designs simulated in MuJoCo as delivered (:mod:`pkmjax.io.simulate`): the
model's own controller (feed-forward motors and PD servos) tracks the cube path at a 1 ms
step; a near-singular design is reported; the simulation command line writes its files."""
import json

import numpy as np
import pytest
from conftest import paper_run_file

from pkmjax.io import simulate as SIM

mujoco = pytest.importorskip("mujoco")
from experiments import mujoco_check as mc  # noqa: E402
from pkmjax.io import mujoco_check as mj  # noqa: E402


@pytest.mark.parametrize("name", [pytest.param(r, marks=() if r == "III" else pytest.mark.slow)
                                  for r in mc.ROBOTS])
def test_tracking_at_one_millisecond(name):
    """At MuJoCo's step of 1 ms, the export's controller (pkmjax's forces as feed-forward,
    the PD loop of pd_gains) tracks the cube path within 1 mm and 0.2 deg; the loops stay
    closed to 1e-4 (m, rad: MuJoCo's soft welds drift with the speed, at 1 ms by 1e-5 to
    5e-5); the PD loop alone does at least five times worse.  Robot III in ``make test``,
    the others in ``make test-slow``."""
    sim, ref, M = mj.tracking(mc.example_robot(name), dt=1e-3)
    s = sim.summary(ref)
    print(name, s)
    assert s["position_mm"] < 1.0 and s["rotation_deg"] < 0.2
    assert s["loop_residual"] < 1e-4 and sim.within()
    pd_only = SIM.simulate(M, ref, feed_forward=False)
    assert pd_only.position_error.max() > 5 * sim.position_error.max()


@pytest.mark.slow
def test_loop_residual_below_1e_6_at_a_quarter_millisecond():
    """At the export's step (0.25 ms) the welds' residual stays below 1e-6 along the whole
    path (it falls with about dt^3), tracking within 0.1 mm."""
    from pkmjax.io.mjcf import TIMESTEP
    assert TIMESTEP == 2.5e-4
    sim, ref, _ = mj.tracking(mc.example_robot("III"), dt=TIMESTEP)
    s = sim.summary(ref)
    print(s)
    assert s["loop_residual"] < 1e-6 and s["position_mm"] < 0.1 and sim.within()


@pytest.mark.slow
def test_near_singular_design_is_reported():
    """The 6-PUS synthesised without a condition limit (condition number 592 along the path)
    leaves its assembly mode in MuJoCo (its inverse dynamics still equal pkmjax's): the
    simulation says it is not within the tolerances, and the report names the condition
    number."""
    from experiments.simulate import report

    robot = mc.example_robot("6-PUS-cond592")
    sim, ref, M = mj.tracking(robot, dt=1e-3)
    assert not sim.within()
    assert sim.position_error.max() > 0.01
    k = np.linspace(0, len(ref.x) - 1, 10).astype(int)
    e_tau = mj.inverse_dynamics_errors(M, mj.export.exported_robot(robot), ref.x[k], ref.q[k],
                                       ref.xd[k], ref.xdd[k])[0]
    assert e_tau < 1e-6
    row = dict(robot="6-PUS", dt=1e-3, samples=len(ref.x), **sim.summary(ref),
               force_agreement=e_tau, condition=592.1, cond_limit=1e3,
               within_tolerances=sim.within())
    text = report(row)
    assert "NOT within the tolerances" in text and "592" in text and "singularity" in text


def test_simulate_cli_writes_report_csv_plot_and_video(tmp_path, capsys):
    """The command line on a tilt sweep's run file (robot III's example design, the study
    sampled at 40 ms): the simulation at the export's step (0.25 ms) tracks within 1 mm and
    0.2 deg with the loops closed to 1e-6; the JSON holds
    the numbers the CSV gives; MuJoCo's inverse dynamics equal pkmjax's along the path;
    the plot, and the GIF where MuJoCo's offscreen renderer has an OpenGL context."""
    import csv

    from experiments import simulate as ex
    run = paper_run_file(tmp_path)
    out = tmp_path / "sim"
    assert ex.main([str(run), "--out", str(out), "--video", "--cache-dir", ""]) == 0
    printed = capsys.readouterr().out
    assert "platform error" in printed and "condition number" in printed
    row = json.loads((out / "6-RRRS_III_0_0_simulation.json").read_text())
    assert row["position_mm"] < 1.0 and row["rotation_deg"] < 0.2
    assert row["loop_residual"] < 1e-6 and row["within_tolerances"]
    assert row["force_agreement"] < 1e-6 and row["samples"] > 40_000
    rows = list(csv.reader(open(out / "6-RRRS_III_0_0_simulation.csv")))
    assert len(rows) - 1 == row["samples"]
    np.testing.assert_allclose(max(float(r[1]) for r in rows[1:]) * 1e3, row["position_mm"],
                               rtol=1e-6)
    assert (out / "6-RRRS_III_0_0_simulation.png").stat().st_size > 20_000
    if row["video"].startswith("not rendered"):
        pytest.skip(f"MuJoCo's offscreen renderer: {row['video']}")
    assert (out / "6-RRRS_III_0_0_simulation.gif").stat().st_size > 50_000
