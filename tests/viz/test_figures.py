"""The study figures on subsets of a study (one angle, one robot): the axes hold every data
point, the tilt axis shows exactly the study's angles (none negative), and each median bar
sits at the median of its valid runs."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pkmjax.viz import tilt_figures as figures  # noqa: E402


def _rows(robots, angles, reps=4, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for rob in robots:
        for a in angles:
            for k in range(reps):
                rows.append(dict(robot=rob, label=f"label-{rob}", nominal_tilt_deg=float(a),
                                 repetition=k, valid=k != 0,  # one invalid run per cell
                                 energy_J=float(rng.uniform(50, 400)),
                                 max_cond=float(rng.uniform(5, 500))))
    return rows


@pytest.mark.parametrize("robots, angles", [(["I", "II", "III", "IV"], [0]), (["III"], [0, 30]),
                                            (["II"], [45]), (["I", "IV"], [0, 10, 90])])
def test_axes_hold_the_data_and_only_the_study_angles(robots, angles):
    rows = _rows(robots, angles)
    ax = figures.plot_vs_tilt(rows, "energy_J", "E [J]")
    ax.figure.canvas.draw()
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    pts = np.concatenate([c.get_offsets() for c in ax.collections])
    valid = [r for r in rows if r["valid"]]
    assert len(pts) == len(valid)
    assert np.all((pts[:, 0] > x0) & (pts[:, 0] < x1)), (pts[:, 0], x0, x1)
    assert np.all((pts[:, 1] >= y0) & (pts[:, 1] <= y1))
    assert sorted(pts[:, 1]) == sorted(r["energy_J"] for r in valid)
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == [f"{float(a):g}" for a in angles]
    assert all(float(t) >= 0 for t in labels)
    # one median bar per robot and angle, at the median of that cell's valid runs
    bars = sorted(float(line.get_ydata()[0]) for line in ax.lines)
    medians = sorted(float(np.median([r["energy_J"] for r in valid
                                      if r["robot"] == rob and r["nominal_tilt_deg"] == a]))
                     for rob in robots for a in angles)
    assert bars == pytest.approx(medians, rel=1e-12)
    plt.close(ax.figure)


def test_no_valid_run_still_draws():
    rows = [dict(r, valid=False) for r in _rows(["III"], [0], reps=2)]
    ax = figures.plot_vs_tilt(rows, "energy_J", "E [J]")
    assert ax.get_yscale() == "linear" and "no valid run yet" in [t.get_text() for t in ax.texts]
    plt.close(ax.figure)


def test_refined_figure_draws_both_energies_of_a_one_angle_subset(tmp_path, monkeypatch):
    """fig9_refined: the left panel holds the swarm energies, the right the refined ones, each
    on axes that contain them; a study without refined energies is an error."""
    rows = _rows(["III"], [30])
    for r in rows:
        r["energy_refined_J"] = r["energy_J"] * 0.9
    axes_drawn = []
    real = figures.plot_vs_tilt
    monkeypatch.setattr(figures, "plot_vs_tilt",
                        lambda *a, **k: axes_drawn.append(real(*a, **k)) or axes_drawn[-1])
    monkeypatch.setattr(figures.plt, "close", lambda fig: None)
    path = figures.fig9_refined(rows, tmp_path / "fig.png")
    assert path.stat().st_size > 0 and len(axes_drawn) == 2
    valid = [r for r in rows if r["valid"]]
    for ax, key in zip(axes_drawn, ("energy_J", "energy_refined_J")):
        pts = np.concatenate([c.get_offsets() for c in ax.collections])
        assert sorted(pts[:, 1]) == pytest.approx(sorted(r[key] for r in valid), rel=1e-12)
        y0, y1 = ax.get_ylim()
        assert np.all((pts[:, 1] >= y0) & (pts[:, 1] <= y1))
        assert [t.get_text() for t in ax.get_xticklabels()] == ["30"]
    plt.close(axes_drawn[0].figure)
    with pytest.raises(ValueError, match="energy_refined_J"):
        figures.fig9_refined(_rows(["III"], [30]), tmp_path / "none.png")
