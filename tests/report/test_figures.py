"""The paper's and the comparison figures: limits a diverged run does not set, mathtext labels
that survive the PNG, the spread over seeds, one colour per observer."""

import io

import numpy as np
import pytest
from matplotlib.text import Text

from teleobs.report import figures, style
from teleobs.scenarios import dump_scenario, load_scenario
from teleobs.simulation import simulate


@pytest.fixture(scope="module")
def params():
    """paper/params for 0.3 s: the EAOB completes, Nicosia diverges at about 0.04 s."""
    runs = {obs: [simulate(load_scenario("paper/params", {"observer": obs, "duration": 0.3}))]
            for obs in ("eaob", "nicosia")}
    assert runs["eaob"][0].status != "diverged" and runs["nicosia"][0].status == "diverged"
    return runs


@pytest.fixture(scope="module")
def noisy():
    """Three seeds of paper/noise for 0.2 s with the EAOB."""
    return [simulate(load_scenario("paper/noise", {"duration": 0.2, "seed": s}))
            for s in range(3)]


def _png(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=style.DPI)
    return buf.getvalue()


def test_y_limits_are_set_by_the_run_that_did_not_diverge(params):
    fig = figures.comparison_figure(params["eaob"], params["nicosia"], "paper/params")
    eaob, nicosia = params["eaob"][0], params["nicosia"][0]
    signals = [eaob.f_h - eaob.f_e_hat, eaob.f_e - eaob.f_e_hat, (eaob.z_m - eaob.z_s) * 1e3]
    blown = [nicosia.f_h - nicosia.f_e_hat, nicosia.f_e - nicosia.f_e_hat,
             (nicosia.z_m - nicosia.z_s) * 1e3]
    main = [ax for ax in fig.axes if ax.get_title(loc="left")]  # the insets have no left title
    assert len(main) == 8
    for r in range(3):
        for c in range(2):
            ax = main[2 * r + c]
            lo, hi = ax.get_ylim()
            y = signals[r][:, c]
            span = max(np.ptp(y), 0.02 * np.abs(y).max(), 1e-9)
            # the EAOB's range, padded by 8% a side; Nicosia's blow-up is outside it
            assert lo >= y.min() - 0.1 * span and hi <= y.max() + 0.1 * span
            b = blown[r][:, c]
            assert b.min() < lo or b.max() > hi
            # ... so the diverged run is drawn clipped, its short life in an inset
            assert ax.child_axes, "no inset for the diverged run"
            assert any(line.get_xdata()[-1] == nicosia.t[-1] for line in ax.child_axes[0].lines)
            assert ax.get_xlim() == (0.0, eaob.duration)
    figures._plt().close(fig)


def test_a_diverged_run_alone_fills_its_axes(params):
    traj = params["nicosia"][0]
    fig = figures.paper_figure(params["nicosia"], "paper/params", "nicosia", "master")
    ax = fig.axes[0]
    # the time axis ends where the data end, not at the scenario's 0.3 s
    assert ax.get_xlim()[1] == pytest.approx(max(traj.t[-1], traj.t_diverged))
    lo, hi = ax.get_ylim()
    calm = style.calm(traj.t, (traj.f_h - traj.f_e_hat)[:, 0], traj.t_diverged)
    assert hi - lo < 2 * (np.ptp(calm) + 1.0)
    assert any("diverged" in t.get_text() for t in ax.texts)
    # the true θ is on scale in the θ panels
    for ax, true in zip(fig.axes[4:6], (1.0, 2.0), strict=True):
        lo, hi = ax.get_ylim()
        assert lo < true < hi
    figures._plt().close(fig)


def test_png_labels_are_mathtext_with_hats(params):
    fig = figures.paper_figure(params["eaob"], "paper/params", "eaob", "slave")
    png = _png(fig)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    texts = [t for t in fig.findobj(Text) if t.get_text()]
    titles = [t.get_text() for t in texts]
    assert r"d) $f_e - \hat{f}_e$ along y" in titles
    assert r"e) $\hat{\theta}_{s,1}$" in titles
    hats = [t for t in texts if r"\hat" in t.get_text()]
    assert hats
    for t in hats:
        # drawn as mathtext (so the hat is a glyph of its own), not as plain characters
        _, is_math = t._preprocess_math(t.get_text())
        assert is_math is True, t.get_text()
    assert not any("_m1" in s or "axis 1" in s for s in titles)
    figures._plt().close(fig)


def test_several_seeds_are_drawn_as_mean_and_band(noisy):
    fig = figures.paper_figure(noisy, "paper/noise", "eaob", "slave")
    ax = fig.axes[2]  # c) f_e − f̂_e along x
    assert len(ax.collections) == 1  # the band
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    y = np.stack([(t.f_e - t.f_e_hat)[:, 0] for t in noisy])
    assert band.min() == pytest.approx(np.percentile(y, 2.5, axis=0).min())
    assert band.max() == pytest.approx(np.percentile(y, 97.5, axis=0).max())
    labels = [line.get_label() for line in ax.lines]
    assert "EAOB, seed 0 (unsettled)" in labels or "EAOB, seed 0 (ok)" in labels
    assert "EAOB, mean" in labels
    mean = next(line for line in ax.lines if line.get_label() == "EAOB, mean")
    assert np.allclose(mean.get_ydata(), y.mean(axis=0))
    figures._plt().close(fig)
    one = figures.paper_figure(noisy[:1], "paper/noise", "eaob", "slave")
    assert not one.axes[2].collections
    figures._plt().close(one)


def test_each_observer_has_one_colour_everywhere(params):
    fig = figures.comparison_figure(params["eaob"], params["nicosia"], "paper/params")
    seen = {}
    for ax in fig.axes:
        for line in ax.lines:
            for obs, name in style.NAMES.items():
                if line.get_label().startswith(name + ","):
                    seen.setdefault(obs, set()).add(line.get_color())
    assert seen == {"eaob": {style.COLOURS["eaob"]}, "nicosia": {style.COLOURS["nicosia"]}}
    assert style.COLOURS["eaob"] != style.COLOURS["nicosia"]
    figures._plt().close(fig)
    fig = figures.paper_figure(params["nicosia"], "paper/params", "nicosia", "master")
    assert fig.axes[0].lines[0].get_color() == style.COLOURS["nicosia"]
    figures._plt().close(fig)


def test_task_axes_are_named_as_the_robot_has_them():
    assert style.axis_names("") == ("x", "y")
    assert style.axis_names(dump_scenario(load_scenario("paper/nominal"))) == ("x", "y")
    ur5 = load_scenario("ur5/contact", {"robot.task_axes": [0, 2]})
    assert style.axis_names(dump_scenario(ur5)) == ("x", "z")
