"""`teleobs reproduce` end to end on short runs, and its report in a real headless browser."""

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from teleobs.batch import RunSpec, run_all
from teleobs.cli import main
from teleobs.report.figures import paper_figure
from teleobs.scenarios import load_scenario
from teleobs.simulation import simulate

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("rep") / "paper"
    assert main(["reproduce", "--out", str(d), "--duration", "0.2", "--seeds", "2",
                 "--jobs", "2"]) == 0
    return d


def test_every_output_is_written(out):
    names = {p.name for p in out.iterdir()}
    for n in range(2, 18):
        assert f"fig{n:02d}.png" in names and f"fig{n:02d}.pdf" in names
    for preset in ("nominal", "params", "noise", "both"):
        assert f"compare_{preset}.png" in names and f"compare_{preset}.pdf" in names
    for f in ("metrics.csv", "metrics.md", "claims.json", "claims.md", "discretisation.md",
              "report.html", "runs.json", "robots.md", "robot_panda_payload.png",
              "robot_ur5_contact.png"):
        assert f in names
    robots = (out / "robots.md").read_text()
    for preset in ("panda/payload", "ur5/contact"):
        assert robots.count(f"| {preset} |") == 2  # a row per observer
        # θ̂ column: a number for the EAOB, "–" for Nicosia, which does not estimate θ
        nicosia = next(r for r in robots.splitlines() if r.startswith(f"| {preset} | nicosia"))
        assert nicosia.split(" | ")[5] == "–"
    claims = json.loads((out / "claims.json").read_text())
    assert [c["id"] for c in claims] == [f"C{i}" for i in range(1, 9)]
    for c in claims:
        assert c["measured"] and len(c["measured"]) == len(c["threshold"]) == len(c["checks"])
        assert c["passed"] == all(c["checks"])
    # metrics.md: θ̂ columns are numbers for the EAOB and "–" for Nicosia (not an estimate)
    for row in (out / "metrics.md").read_text().splitlines()[2:]:
        cells = row.split(" | ")
        assert (cells[-2:] == ["–, –", "–, – |"]) is (cells[1] == "nicosia"), row
    csv_lines = (out / "metrics.csv").read_text().strip().splitlines()
    assert len(csv_lines) == 1 + 8
    study = (out / "discretisation.md").read_text()
    for disc in ("kalman-bucy", "cd-ekf", "discrete"):
        assert disc in study
    assert "| 0.1 |" in study and "| 1 |" in study


def test_existing_output_is_refused(out, capsys):
    assert main(["reproduce", "--out", str(out), "--duration", "0.1"]) == 2
    assert "already exists" in capsys.readouterr().err


def test_report_loads_in_a_headless_browser(out, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs it with apt)")
        pytest.skip("chromium is not installed here")
    url = (out / "report.html").as_uri()
    dom = subprocess.run([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'u1'}",
                          "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    loaded = re.search(r'data-images-loaded="(\d+)/(\d+)"', dom)
    assert loaded, "the page's load check did not run"
    ok, total = map(int, loaded.groups())
    assert total == 22 and ok == total
    assert '<table id="claims">' in dom and "C8" in dom
    shot = tmp_path / "shot.png"
    subprocess.run([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'u2'}",
                    "--window-size=1280,1600", f"--screenshot={shot}", url],
                   capture_output=True, timeout=120)
    assert shot.exists() and shot.stat().st_size > 20_000


def test_results_do_not_depend_on_jobs():
    specs = [RunSpec("paper/noise", obs, seed, (("duration", 0.05),))
             for obs in ("eaob", "nicosia") for seed in (0, 1)]
    one, two = run_all(specs, jobs=1), run_all(specs, jobs=2)
    assert list(one) == list(two)
    for key in one:
        assert json.dumps(one[key].metrics) == json.dumps(two[key].metrics)


def test_diverged_run_is_drawn_up_to_divergence_with_a_calm_axis():
    traj = simulate(load_scenario("paper/params", {"observer": "nicosia", "duration": 0.3}))
    assert traj.status == "diverged"
    fig = paper_figure(traj, "paper/params", "nicosia", "master")
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    calm = (traj.f_h - traj.f_e_hat)[traj.t <= 0.9 * traj.t_diverged, 0]
    assert hi - lo < 2 * (np.ptp(calm) + 1.0)
    assert ax.get_xlim() == (0.0, traj.duration)
    assert any("diverged" in t.get_text() for t in ax.texts)
