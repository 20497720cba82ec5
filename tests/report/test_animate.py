"""`teleobs animate`: the arms' skeletons, the frames of every preset with both observers (GIF,
MP4, the HTML player in a real headless browser), a diverged run, and the command line."""

import base64
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
from browser import FLAGS, chromium
from PIL import Image

from teleobs.cli import main
from teleobs.model import Planar2R
from teleobs.model.registry import ROBOTS
from teleobs.report.animate import (
    FIGSIZE,
    FRAME_DPI,
    VideoUnavailable,
    animate,
    frame_count,
)
from teleobs.report.rundir import scenario_of
from teleobs.scenarios import load_scenario, preset_ids
from teleobs.simulation import Trajectory, simulate

DURATION, FPS = 0.3, 10
SIZE = (int(FIGSIZE[0] * FRAME_DPI), int(FIGSIZE[1] * FRAME_DPI))  # (width, height) px
# the delay presets differ from one another in the channel only: one case per method
CASES = [(pid, obs) for pid in preset_ids() if not pid.startswith("delay/")
         for obs in ("eaob", "nicosia")] + [("delay/intercontinental-none", "eaob"),
                                            ("delay/geo-wave", "eaob"),
                                            ("delay/intercontinental-tdpa", "nicosia")]
#: the fast lane's cases: the closed-form arm, a URDF robot, a wave channel under delay
FAST = {("paper/nominal", "eaob"), ("panda/payload", "eaob"), ("delay/geo-wave", "eaob")}
CRIMSON = np.array([220, 20, 60])  # style.DIVERGED


def expected_frames(t_last, speed, fps):
    """The documented rule: frames k = 0 … floor(t_last · fps / speed)."""
    return math.floor(t_last * fps / speed + 1e-9) + 1



def dump_dom(path, profile, logging=False):
    """The page's DOM after load (and Chromium's stderr) in headless Chromium."""
    extra = ["--enable-logging=stderr", "--v=1"] if logging else []
    done = subprocess.run([chromium(), *FLAGS, *extra, f"--user-data-dir={profile}",
                           "--dump-dom", path.as_uri()], capture_output=True, text=True,
                          timeout=120)
    return done.stdout, done.stderr


def gif_frames(path):
    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
        return im.size, im.info.get("loop"), frames


def html_frames(path):
    text = path.read_text(encoding="utf-8")
    frames = json.loads(re.search(r"const FRAMES = (\[.*?\]);", text, re.S).group(1))
    return text, frames


# -- skeleton --------------------------------------------------------------------------------


@pytest.mark.parametrize("lengths", [(1.0, 1.0), (0.7, 1.3)])
def test_planar_skeleton_is_base_elbow_tip(lengths, rng):
    arm = Planar2R(link_lengths=lengths)
    for _ in range(5):
        q = rng.uniform(-3, 3, 2)
        pts = arm.skeleton(q)
        assert pts.shape == (3, 3)
        np.testing.assert_array_equal(pts[0], 0.0)
        np.testing.assert_array_equal(pts[:, 2], 0.0)
        np.testing.assert_allclose(pts[1, :2], lengths[0] * np.array([np.cos(q[0]),
                                                                      np.sin(q[0])]))
        np.testing.assert_allclose(pts[-1, :2], arm.forward_kinematics(q), atol=1e-12)


@pytest.mark.parametrize("preset, backend", [("paper/nominal", "pinocchio"),
                                             ("panda/payload", None), ("ur5/contact", None)])
def test_pinocchio_skeleton_ends_at_the_end_effector(preset, backend, rng):
    sc = load_scenario(preset)
    model = ROBOTS[sc.robot.kind](sc.robot, backend or sc.model.backend)
    axes = list(model.axes)
    for _ in range(5):
        q = rng.uniform(-2, 2, model.nq)
        pts = model.skeleton(q)
        assert pts.shape == (model.nq + 1, 3) and np.all(np.isfinite(pts))
        np.testing.assert_allclose(pts[-1, axes], model.forward_kinematics(q), atol=1e-12)
        # the links are rigid: the distance between consecutive points does not depend on q
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        again = np.linalg.norm(np.diff(model.skeleton(rng.uniform(-2, 2, model.nq)), axis=0),
                               axis=1)
        np.testing.assert_allclose(step, again, atol=1e-12)
    if backend == "pinocchio":  # the paper's arm through Pinocchio: the closed form's points
        closed = ROBOTS["planar2r"](sc.robot, "closed-form")
        q = rng.uniform(-3, 3, 2)
        np.testing.assert_allclose(model.skeleton(q), closed.skeleton(q), atol=1e-12)


# -- every preset, both observers ---------------------------------------------------------------


def test_frame_count_rule():
    assert frame_count(10.0, 1.0, 20) == 201
    assert frame_count(0.3, 1.0, 10) == 4
    assert frame_count(0.30000000000000004, 1.0, 10) == 4
    assert frame_count(0.29999999999999998, 1.0, 10) == 4
    assert frame_count(10.0, 4.0, 20) == 51
    assert frame_count(0.041, 0.25, 50) == 9
    assert frame_count(0.0, 1.0, 20) == 1


@pytest.fixture(scope="module")
def animated(tmp_path_factory):
    """One short run per (preset, observer), saved, loaded and animated (GIF and HTML)."""
    cache = {}

    def get(pid, obs):
        if (pid, obs) not in cache:
            d = tmp_path_factory.mktemp(f"{pid.replace('/', '-')}-{obs}")
            sim = simulate(load_scenario(pid, {"observer": obs, "duration": DURATION}))
            sim.save(d / "trajectory.npz")
            traj = Trajectory.load(d / "trajectory.npz")
            written = animate(traj, d / "animation", fps=FPS)
            cache[pid, obs] = traj, d / "animation", written
        return cache[pid, obs]

    return get


@pytest.mark.parametrize("pid, obs", [pytest.param(p, o, marks=() if (p, o) in FAST else
                                                   pytest.mark.slow) for p, o in CASES],
                         ids=[f"{p}-{o}" for p, o in CASES])
def test_every_preset_animates_into_a_gif_and_a_page(animated, pid, obs, tmp_path):
    traj, out, written = animated(pid, obs)
    assert [p.name for p in written] == ["animation.gif", "animation.html"]
    n = expected_frames(float(traj.t[-1]), 1.0, FPS)
    if traj.status != "diverged":
        assert n == 4
    size, loop, frames = gif_frames(out / "animation.gif")
    assert size == SIZE and loop == 0 and len(frames) == n
    with Image.open(out / "animation.gif") as im:
        assert im.info["duration"] == 1000 / FPS
    for frame in frames:  # a drawing: mostly white, with dark lines
        assert (frame == 255).all(axis=2).mean() > 0.5 and (frame < 100).any()
    text, pngs = html_frames(out / "animation.html")
    assert len(pngs) == n and "http://" not in text and "https://" not in text
    first = base64.b64decode(pngs[0].removeprefix("data:image/png;base64,"))
    assert first.startswith(b"\x89PNG")
    dom, _ = dump_dom(out / "animation.html", tmp_path / "profile")
    assert f'data-frames="{n}"' in dom
    assert "data-errors" not in dom
    assert 'src="data:image/png;base64,' in dom  # the player showed a frame
    for control in ('<button id="play"', '<input id="scrub" type="range"', '<select id="speed"',
                    '<span id="time">t = '):
        assert control in dom


def test_urdf_frames_differ_from_planar(animated):
    # a 3-D drawing (panda) and a planar one share no frame: the kind picks the drawing
    _, panda, _ = animated("panda/payload", "eaob")
    _, paper, _ = animated("paper/nominal", "eaob")
    a, b = gif_frames(panda / "animation.gif")[2][0], gif_frames(paper / "animation.gif")[2][0]
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 1


def test_the_page_logs_no_console_error(animated, tmp_path):
    _, out, _ = animated("ur5/contact", "nicosia")
    dom, log = dump_dom(out / "animation.html", tmp_path / "profile", logging=True)
    assert 'data-frames="4"' in dom
    bad = [line for line in log.splitlines() if "Uncaught" in line or ":ERROR:CONSOLE" in line]
    assert bad == []
    # the same checks catch a script error: the page with one is reported
    broken = tmp_path / "broken.html"
    broken.write_text((out / "animation.html").read_text().replace(
        "const FPS = ", "noSuchFunction(); const FPS = "))
    dom, log = dump_dom(broken, tmp_path / "profile2", logging=True)
    assert "data-errors" in dom and "noSuchFunction" in dom
    assert any("Uncaught" in line for line in log.splitlines())


def test_mp4_has_the_expected_frames(animated, tmp_path):
    import imageio_ffmpeg

    traj, _, _ = animated("paper/noise", "eaob")
    written = animate(traj, tmp_path, formats=("mp4",), speed=0.5, fps=20)
    assert [p.name for p in written] == ["animation.mp4"]
    n = expected_frames(float(traj.t[-1]), 0.5, 20)
    assert n == 13
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(written[0]))
    assert frames == n and secs == pytest.approx(n / 20, abs=0.06)


def test_mp4_without_ffmpeg_is_one_line(animated, tmp_path, monkeypatch):
    traj, _, _ = animated("paper/nominal", "eaob")
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    with pytest.raises(VideoUnavailable) as info:
        animate(traj, tmp_path / "x", formats=("mp4", "html"))
    assert str(info.value) == 'MP4 needs ffmpeg: pip install -e ".[video]"'
    assert isinstance(info.value, ImportError) and not (tmp_path / "x").exists()


def test_diverged_run_animates_to_its_end(tmp_path):
    traj = simulate(load_scenario("paper/params", {"observer": "nicosia", "duration": 0.3}))
    assert traj.status == "diverged"
    t_last = float(traj.t[-1])
    assert t_last < traj.t_diverged < DURATION
    speed, fps = 0.25, 50
    n = expected_frames(t_last, speed, fps)
    assert n == frame_count(t_last, speed, fps) and n > 3
    written = animate(traj, tmp_path, speed=speed, fps=fps)
    size, _, frames = gif_frames(written[0])
    assert size == SIZE and len(frames) == n
    # the words "diverged at ..." (crimson) on the frame that reaches the divergence only
    red = [int((np.abs(f.astype(int) - CRIMSON).sum(axis=2) < 60).sum()) for f in frames]
    assert red[-1] > 20 and red[0] == 0
    text, pngs = html_frames(written[1])
    assert len(pngs) == n and f"diverged at {traj.t_diverged:.4g} s" in text
    assert scenario_of(traj).name == "paper/params"


@pytest.mark.parametrize("pid, env", [
    ("paper/nominal", {"environment.kind": "wall", "environment.normal": [0.6, 0.8],
                       "environment.rest": [1.5, 1.0], "environment.stiffness": 50.0}),
    ("ur5/contact", {"environment.kind": "spring", "environment.rest": [0.3, 0.2],
                     "environment.normal": [], "environment.stiffness": 50.0}),
], ids=["planar-wall", "urdf-spring"])
def test_the_other_environments_are_drawn(pid, env, tmp_path):
    traj = simulate(load_scenario(pid, {"duration": 0.1, **env}))
    written = animate(traj, tmp_path, formats=("gif",), fps=FPS)
    size, _, frames = gif_frames(written[0])
    assert size == SIZE and len(frames) == expected_frames(float(traj.t[-1]), 1.0, FPS) == 2


def test_speed_and_fps_set_the_frames(animated, tmp_path):
    traj, _, _ = animated("paper/nominal", "nicosia")
    assert traj.status != "diverged"
    written = animate(traj, tmp_path, formats=("gif",), speed=0.25, fps=20)
    n = expected_frames(float(traj.t[-1]), 0.25, 20)
    assert n == 25  # 0.0125 s apart: the times shown (3 decimals) tell every frame apart
    _, _, frames = gif_frames(written[0])
    assert len(frames) == n


# -- the command line ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli") / "run"
    assert main(["run", "paper/nominal", "--set", f"duration={DURATION}", "--out", str(d)]) == 0
    return d


def test_cli_writes_the_gif_and_the_page(run_dir, capsys):
    capsys.readouterr()
    assert main(["animate", str(run_dir), "--fps", str(FPS)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and "animation.gif" in out[0] and "animation.html" in out[0]
    d = run_dir / "animation"
    assert sorted(p.name for p in d.iterdir()) == [".teleobs-run", "animation.gif",
                                                  "animation.html"]
    size, _, frames = gif_frames(d / "animation.gif")
    assert size == SIZE and len(frames) == expected_frames(DURATION, 1.0, FPS)
    # an existing output is not replaced without --force, and is with it
    before = (d / "animation.gif").read_bytes()
    mtime = (d / "animation.gif").stat().st_mtime_ns
    assert main(["animate", str(run_dir), "--fps", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already exists" in err[0] and "--force" in err[0]
    assert (d / "animation.gif").read_bytes() == before
    assert (d / "animation.gif").stat().st_mtime_ns == mtime
    assert main(["animate", str(run_dir), "--fps", "5", "--force"]) == 0
    assert len(gif_frames(d / "animation.gif")[2]) == expected_frames(DURATION, 1.0, 5)


def test_cli_mp4_into_out(run_dir, tmp_path, capsys):
    import imageio_ffmpeg

    out = tmp_path / "video"
    assert main(["animate", str(run_dir), "--format", "mp4", "--fps", "10", "--speed", "0.5",
                 "--out", str(out)]) == 0
    assert "animation.mp4" in capsys.readouterr().out
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out / "animation.mp4"))
    assert frames == expected_frames(DURATION, 0.5, 10)
    assert (out / "animation.html").is_file() and not (out / "animation.gif").exists()


@pytest.mark.parametrize("content", [None, b"not an npz", b"PK\x03\x04 truncated"],
                         ids=["missing", "garbage", "truncated-zip"])
def test_cli_bad_run_dir_is_one_line_and_writes_nothing(tmp_path, capsys, content):
    run = tmp_path / "run"
    if content is not None:
        run.mkdir()
        (run / "trajectory.npz").write_bytes(content)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert main(["animate", str(run)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("teleobs: error: ") and captured.out == ""
    named = str(run) if content is None else str(run / "trajectory.npz")
    assert repr(named) in err[0]
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_cli_refuses_to_write_over_the_run(run_dir, capsys):
    assert main(["animate", str(run_dir), "--out", str(run_dir), "--force"]) == 2
    assert "holds the run" in capsys.readouterr().err
    assert (run_dir / "trajectory.npz").is_file()


def test_cli_refuses_a_gif_rate_out_of_range(run_dir, tmp_path, capsys):
    assert main(["animate", str(run_dir), "--fps", "60", "--out", str(tmp_path / "a")]) == 2
    assert "fps = 60" in capsys.readouterr().err and not (tmp_path / "a").exists()


def test_still_is_the_frame_at_that_time(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", "paper/nominal", "--set", "duration=0.3", "--out", str(run)]) == 0
    assert main(["animate", str(run), "--fps", "10", "--still", "0.2"]) == 0
    assert "still.png" in capsys.readouterr().out
    with Image.open(run / "animation" / "still.png") as still, \
            Image.open(run / "animation" / "animation.gif") as gif:
        assert still.size == SIZE
        mine = np.asarray(still.convert("RGB"), dtype=float)
        diffs = []
        for k in range(gif.n_frames):  # t = 0, 0.1, 0.2, 0.3 s at 10 frames a second
            gif.seek(k)
            diffs.append(np.abs(mine - np.asarray(gif.convert("RGB"), dtype=float)).mean())
        # the GIF's frames are palette images of the same renders: the nearest is frame 2
        assert int(np.argmin(diffs)) == 2 and diffs[2] < 0.5 * min(diffs[:2] + diffs[3:])
    assert main(["animate", str(run), "--out", str(tmp_path / "a"), "--still", "5"]) == 2
    assert "--still = 5: not within the run" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()


def test_gif_delays_keep_real_time_for_any_rate():
    from teleobs.report.animate import gif_durations

    for fps in (7, 10, 15, 20, 24, 30, 40, 50):
        d = gif_durations(301, fps)
        assert all(x % 10 == 0 and x > 0 for x in d)
        # the delays add up to the frames' real time, within one hundredth of a second
        assert abs(sum(d) - 301 * 1000 / fps) <= 5
