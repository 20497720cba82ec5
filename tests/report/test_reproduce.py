"""`teleobs reproduce` end to end on short runs, and its report in a real headless browser."""

import json
import re
import subprocess

import numpy as np
import pytest
from browser import FLAGS, chromium
from PIL import Image

from teleobs.batch import RunSpec, run_all
from teleobs.cli import main
from teleobs.report import forcelaw, style

# its module-scoped runs are costly (a minute): one worker takes the whole module, and the
# fast lane leaves it out (`test_tables.py`, `test_delay.py`, `test_forcelaw.py` and
# `test_figures.py` check its parts)
pytestmark = [pytest.mark.xdist_group("reproduce"), pytest.mark.slow]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("rep") / "paper"
    # the force-law map's quick grid at one set-up, not 4: its 20 s runs are most of the
    # study's work, and its own tests check the map (tests/report/test_forcelaw.py)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(forcelaw, "QUICK_SETUPS", 1)
        assert main(["reproduce", "--out", str(d), "--duration", "0.2", "--seeds", "2",
                     "--jobs", "2"]) == 0
    return d


def test_every_output_is_written(out):
    names = {p.name for p in out.iterdir()}
    for ext in style.FORMATS:
        for n in range(2, 18):
            assert f"fig{n:02d}.{ext}" in names
        for preset in ("nominal", "params", "noise", "both"):
            assert f"compare_{preset}.{ext}" in names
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
    # the force-law map: the quick count of set-ups, every panel, both runs of each
    law = out / "forcelaw"
    for f in ("runs.csv", "summary.csv", *(f"map.{ext}" for ext in style.FORMATS)):
        assert (law / f).is_file(), f
    runs = (law / "runs.csv").read_text().strip().splitlines()
    assert len(runs) == 1 + 1 * 3 * 2 * 2 * 2  # set-ups × tunings × starts × laws × perturbed
    assert len((law / "summary.csv").read_text().strip().splitlines()) == 1 + 12


def test_existing_output_is_refused(out, capsys):
    assert main(["reproduce", "--out", str(out), "--duration", "0.1"]) == 2
    assert "already exists" in capsys.readouterr().err



def test_report_links_and_contents(out):
    page = (out / "report.html").read_text()
    ids = set(re.findall(r'id="([^"]+)"', page))
    hrefs = re.findall(r'href="([^"]+)"', page)
    anchors = [h[1:] for h in hrefs if h.startswith("#")]
    files = [h for h in hrefs if not h.startswith("#")]
    # a table of contents whose every entry has its target
    assert '<nav class="toc">' in page and len(anchors) >= 10
    assert all(a in ids for a in anchors), set(anchors) - ids
    # every figure in every format written, beside the report
    assert files and all((out / f).is_file() for f in files), [f for f in files
                                                               if not (out / f).is_file()]
    # the paper's case order, then the robots
    order = [page.index(f'id="{c}"') for c in ("paper-nominal", "paper-params", "paper-noise",
                                               "paper-both", "panda-payload", "ur5-contact")]
    assert order == sorted(order)
    # a figure's title is in its image only: no caption repeats it
    assert "The master side performance" not in page.split("<figure", 1)[1]
    # the animation of paper/nominal, embedded, with its player beside the report
    assert 'src="data:image/gif;base64,' in page
    assert "animation/animation.html" in files
    # tables scroll inside their own box
    # the delay study's table and the force-law map's too
    assert page.count('<div class="scroll"><table') == 6
    assert 'id="forcelaw"' in page


def test_report_loads_in_a_headless_browser(out, tmp_path):
    exe = chromium()
    url = (out / "report.html").as_uri()
    dom = subprocess.run([exe, *FLAGS, f"--user-data-dir={tmp_path / 'u1'}",
                          "--window-size=700,1000", "--dump-dom", url], capture_output=True,
                         text=True, timeout=120).stdout
    # readable at 700 px: the page itself never scrolls sideways (tables scroll in their box)
    width = re.search(r'data-width="(\d+)/(\d+)"', dom)
    assert width and int(width.group(1)) <= int(width.group(2)) == 700, width
    loaded = re.search(r'data-images-loaded="(\d+)/(\d+)"', dom)
    assert loaded, "the page's load check did not run"
    ok, total = map(int, loaded.groups())
    # 16 paper figures, 4 comparisons, 2 robots, 7 per-run figures for each of 6 cases, and
    # the animation
    # + the delay study's two figures and the force-law map
    assert total == 22 + 6 * 7 + 1 + 2 + 1 and ok == total
    assert '<table id="claims">' in dom and "C8" in dom
    for width in (700, 1280):
        shot = tmp_path / f"shot{width}.png"
        subprocess.run([exe, *FLAGS, f"--user-data-dir={tmp_path / 'u2'}",
                        f"--window-size={width},1600", f"--screenshot={shot}", url],
                       capture_output=True, timeout=120)
        image = np.asarray(Image.open(shot).convert("L"), dtype=float)
        assert image.shape == (1600, width)
        # not blank: text and tables make dark pixels across the page's width and height
        dark = image < 128
        assert dark.mean() > 0.01
        rows = np.flatnonzero(dark.any(axis=1))
        assert rows.max() - rows.min() > 1000


def test_results_do_not_depend_on_jobs():
    specs = [RunSpec("paper/noise", obs, seed, (("duration", 0.05),))
             for obs in ("eaob", "nicosia") for seed in (0, 1)]
    one, two = run_all(specs, jobs=1), run_all(specs, jobs=2)
    assert list(one) == list(two)
    for key in one:
        assert json.dumps(one[key].metrics) == json.dumps(two[key].metrics)
