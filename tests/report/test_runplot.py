"""`teleobs plot` (and `teleobs run --plot`): every figure of a run, on every shipped preset with
both observers, a diverged run drawn to its end, and the command's errors."""

import numpy as np
import pytest
from PIL import Image

from teleobs.cli import main
from teleobs.report import runplot, style
from teleobs.scenarios import load_scenario, preset_ids
from teleobs.simulation import Trajectory, simulate

# the delay presets differ from one another in the channel only: one case per method
CASES = [(pid, obs) for pid in preset_ids() if not pid.startswith("delay/")
         for obs in ("eaob", "nicosia")] + [("delay/intercontinental-none", "eaob"),
                                            ("delay/geo-wave", "eaob"),
                                            ("delay/intercontinental-tdpa", "nicosia")]


def _check_outputs(out, traj):
    """Every figure in every format of `style.FORMATS` (the tests' settings, or a user's in
    the test marked `real_figures`), each PNG at `style.DPI` and drawn on."""
    for which in runplot.FIGURES:
        png, pdf = out / f"{which}.png", out / f"{which}.pdf"
        assert pdf.exists() is ("pdf" in style.FORMATS)
        if "pdf" in style.FORMATS:
            assert pdf.read_bytes()[:5] == b"%PDF-"
        fig = runplot.run_figure(traj, which)
        w, h = fig.get_size_inches() * style.DPI
        for ax in fig.axes:  # every panel drawn has a curve of the run's data
            if ax.axison:
                assert any(np.isfinite(np.asarray(line.get_ydata(), float)).sum() >= 2
                           for line in ax.lines), (which, ax.get_title(loc="left"))
        runplot._plt().close(fig)
        with Image.open(png) as image:
            assert image.format == "PNG"
            assert image.size == (round(w), round(h))
            # drawn on: a figure is not a blank canvas
            grey = np.asarray(image.convert("L"))
            assert (grey < 128).mean() > 0.005


@pytest.mark.slow
@pytest.mark.parametrize(("pid", "obs"), CASES)
def test_every_figure_of_every_preset(tmp_path, pid, obs):
    traj = simulate(load_scenario(pid, {"observer": obs, "duration": 0.2}))
    written = runplot.plot_run(traj, tmp_path)
    assert len(written) == len(style.FORMATS) * len(runplot.FIGURES)
    _check_outputs(tmp_path, traj)


@pytest.mark.real_figures
def test_a_figure_at_the_users_settings(tmp_path):
    """What a user gets (the other tests write low-resolution PNGs only, `conftest.py`): a PNG
    at 150 dpi and a PDF of each figure."""
    assert style.FORMATS == ("png", "pdf") and style.DPI == 150
    traj = simulate(load_scenario("paper/nominal", {"duration": 0.05}))
    fig = runplot.run_figure(traj, "forces")
    size = tuple(round(x) for x in fig.get_size_inches() * 150)
    assert style.save(fig, tmp_path / "forces") == [tmp_path / "forces.png",
                                                    tmp_path / "forces.pdf"]
    assert (tmp_path / "forces.pdf").read_bytes()[:5] == b"%PDF-"
    with Image.open(tmp_path / "forces.png") as image:
        assert image.format == "PNG" and image.size == size


def _overlaps(fig):
    """Pairs of panels whose drawn extents (labels, ticks and titles included) overlap;
    twin axes (one position, two y-axes) count as one panel."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    panels = {}
    for ax in fig.axes:
        if ax.axison:
            key = tuple(np.round(ax.get_position().bounds, 6))
            box = ax.get_tightbbox(renderer)
            panels[key] = box if key not in panels else type(box).union([panels[key], box])
    boxes = list(panels.values())
    return [(i, j) for i in range(len(boxes)) for j in range(i + 1, len(boxes))
            if boxes[i].overlaps(boxes[j])
            and min(boxes[i].x1, boxes[j].x1) - max(boxes[i].x0, boxes[j].x0) > 1
            and min(boxes[i].y1, boxes[j].y1) - max(boxes[i].y0, boxes[j].y0) > 1]


@pytest.mark.real_figures
@pytest.mark.parametrize("which", list(runplot.FIGURES))
def test_at_the_users_settings_no_panel_covers_another(which):
    """The constrained layout of a user's figures keeps every panel's labels clear of the
    others' (the tests draw without it, `conftest.py`)."""
    assert style.LAYOUT == "constrained"
    traj = simulate(load_scenario("paper/nominal", {"duration": 0.05}))
    fig = runplot.run_figure(traj, which)
    assert type(fig.get_layout_engine()).__name__ == "ConstrainedLayoutEngine"
    assert _overlaps(fig) == []
    runplot._plt().close(fig)


@pytest.mark.parametrize("which", ["errors", "positions", "filter"])
def test_without_a_layout_engine_the_panels_overlap(which):
    """The control of the test above: drawn without a layout engine (the tests' settings),
    these figures' panels overlap, and `_overlaps` sees it."""
    assert style.LAYOUT is None
    traj = simulate(load_scenario("paper/nominal", {"duration": 0.05}))
    fig = runplot.run_figure(traj, which)
    assert _overlaps(fig) != []
    runplot._plt().close(fig)


@pytest.mark.slow
def test_run_plot_then_plot_again(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", "panda/payload", "--set", "duration=0.1", "--out", str(run),
                 "--plot"]) == 0
    assert "plots/" in capsys.readouterr().out
    assert main(["plot", str(run), "--out", str(tmp_path / "p")]) == 0
    said = capsys.readouterr().out.rstrip()  # "wrote …/{forces,…}.png and .pdf" for a user
    assert said.endswith("}." + " and .".join(style.FORMATS)), said
    traj = Trajectory.load(run / "trajectory.npz")
    _check_outputs(run / "plots", traj)
    # a URDF robot's task axes by their names; Nicosia has no θ to draw
    fig = runplot.run_figure(traj, "forces")
    assert [ax.get_title(loc="left") for ax in fig.axes] == ["forces along x", "forces along y"]
    runplot._plt().close(fig)
    # teleobs plot: RUN_DIR/plots exists already, so it is refused, then --out elsewhere
    before = (run / "plots" / "forces.png").read_bytes()
    assert main(["plot", str(run)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert (run / "plots" / "forces.png").read_bytes() == before
    assert main(["plot", str(run), "--force"]) == 0  # run --plot marked them as teleobs's
    _check_outputs(run / "plots", traj)
    assert main(["plot", str(run), "--out", str(tmp_path / "again")]) == 0
    assert sorted(p.name for p in (tmp_path / "again").iterdir() if p.suffix == ".png") == \
        sorted(f"{w}.png" for w in runplot.FIGURES)


def test_nicosia_theta_is_not_drawn_as_an_estimate(tmp_path):
    traj = simulate(load_scenario("paper/nominal", {"observer": "nicosia", "duration": 0.05}))
    fig = runplot.run_figure(traj, "theta")
    words = " ".join(t.get_text() for ax in fig.axes for t in ax.texts)
    assert "Nicosia does not estimate θ" in words
    assert not any(ax.lines for ax in fig.axes)
    runplot._plt().close(fig)


@pytest.mark.slow
def test_a_diverged_run_is_drawn_to_its_end(tmp_path):
    traj = simulate(load_scenario("paper/params", {"observer": "nicosia", "duration": 0.3}))
    assert traj.status == "diverged"
    end = max(traj.t[-1], traj.t_diverged)
    for which in ("forces", "errors", "positions", "torques"):
        fig = runplot.run_figure(traj, which)
        for ax in fig.axes:
            assert ax.get_xlim() == pytest.approx((0.0, end))
            assert any(line.get_xdata()[0] == traj.t_diverged and line.get_linestyle() == "--"
                       for line in ax.lines), "divergence not marked"
        runplot._plt().close(fig)
    fig = runplot.run_figure(traj, "forces")
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    calm = [style.calm(traj.t, s[:, 0], traj.t_diverged)
            for s in (traj.f_h, traj.f_h_hat, traj.f_e, traj.f_e_hat)]
    low, high = min(c.min() for c in calm), max(c.max() for c in calm)
    # the calm part, padded by 8% a side, not the blow-up after it
    assert lo >= low - 0.1 * (high - low) and hi <= high + 0.1 * (high - low)
    assert "diverged at" in fig._suptitle.get_text()
    runplot._plt().close(fig)
    runplot.plot_run(traj, tmp_path)
    _check_outputs(tmp_path, traj)


def test_paths_show_the_environment():
    spring = simulate(load_scenario("paper/nominal", {"duration": 0.05}))
    fig = runplot.run_figure(spring, "paths")
    labels = [line.get_label() for line in fig.axes[0].lines]
    assert "spring anchor" in labels
    anchor = next(line for line in fig.axes[0].lines if line.get_label() == "spring anchor")
    assert list(anchor.get_xydata()[0]) == list(load_scenario("paper/nominal").environment.rest)
    runplot._plt().close(fig)
    wall = simulate(load_scenario("panda/payload", {"duration": 0.02}))
    fig = runplot.run_figure(wall, "paths")
    line = next(line for line in fig.axes[0].lines if line.get_label() == "wall")
    # the wall x = 0.337 m (normal along x) is a vertical line in the x–y plane
    assert np.allclose(line.get_xdata(), 0.337)
    runplot._plt().close(fig)


@pytest.mark.parametrize("make", ["missing", "no-trajectory", "garbage"])
def test_plot_errors_are_one_line(tmp_path, capsys, make):
    d = tmp_path / "run"
    if make != "missing":
        d.mkdir()
    if make == "garbage":
        (d / "trajectory.npz").write_text("not an npz")
    assert main(["plot", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(d) in err
    assert not (d / "plots").exists()


@pytest.mark.slow
def test_no_text_relies_on_a_combining_hat(tmp_path):
    """U+0302 after a letter is lost at PNG resolution: every hat is mathtext."""
    from matplotlib.text import Text

    from teleobs.report import figures

    nic = simulate(load_scenario("paper/params", {"observer": "nicosia", "duration": 0.1}))
    eaob = simulate(load_scenario("paper/params", {"duration": 0.1}))
    figs = [runplot.run_figure(t, w) for t in (nic, eaob) for w in runplot.FIGURES]
    figs += [figures.paper_figure([t], "paper/params", t.observer, side)
             for t in (nic, eaob) for side in ("master", "slave")]
    figs.append(figures.comparison_figure([eaob], [nic], "paper/params"))
    for fig in figs:
        for text in fig.findobj(Text):
            assert "\u0302" not in text.get_text(), text.get_text()
        runplot._plt().close(fig)


def test_a_diverged_run_leaves_room_for_the_true_forces():
    traj = simulate(load_scenario("paper/params", {"observer": "nicosia", "duration": 0.3}))
    fig = runplot.run_figure(traj, "forces")
    for c, ax in enumerate(fig.axes):
        lo, hi = ax.get_ylim()
        true = np.concatenate([traj.f_h[:, c], traj.f_e[:, c]])
        # the true forces (about 5 N) are not a flat line under the estimates' blow-up (200 N)
        assert np.ptp(true) > 0.2 * (hi - lo), (np.ptp(true), lo, hi)
    runplot._plt().close(fig)


def test_plot_never_replaces_the_run_or_another_output(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", "paper/nominal", "--set", "duration=0.05", "--out", str(run)]) == 0
    other = tmp_path / "other"
    assert main(["run", "paper/nominal", "--set", "duration=0.05", "--out", str(other)]) == 0
    capsys.readouterr()
    for out in (run, tmp_path):
        assert main(["plot", str(run), "--out", str(out), "--force"]) == 2
        assert "holds the run it would draw" in capsys.readouterr().err
    assert main(["plot", str(run), "--out", str(other), "--force"]) == 2
    assert "replaces only its own kind" in capsys.readouterr().err
    assert main(["animate", str(run), "--out", str(other), "--force"]) == 2
    assert "replaces only its own kind" in capsys.readouterr().err
    for d in (run, other):
        assert (d / "trajectory.npz").is_file() and (d / "metrics.json").is_file()
