"""report.html per run and index.html per folder of runs: written with the run, read from the folder's files,
and checked as a person sees them in headless Chromium (skipped, with the reason, when it is not installed)."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from browser import Browser, chromium_path

from dezniro import runner
from dezniro.report import write_index, write_report
from dezniro.report.html import fmt_value, markdown_to_html, unit_of
from dezniro.tasks import load

needs_chromium = pytest.mark.skipif(
    chromium_path() is None,
    reason="Debian's chromium is not installed (the Makefile installs it as root: apt-get install chromium)",
)


class Rows(HTMLParser):
    """The cells of every table row with a class, and the text of the element with id='verdict'."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[str, list[str]]] = []
        self.verdict = ""
        self._row: list[str] | None = None
        self._cls = ""
        self._in_verdict = 0
        self.first_block: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "tr" and a.get("class"):
            self._row, self._cls = [], a["class"] or ""
        elif tag == "td" and self._row is not None:
            self._row.append("")
        if a.get("id") == "verdict":
            self._in_verdict = 1
        if tag == "div" and self.first_block is None:
            self.first_block = a.get("id")

    def handle_endtag(self, tag: str) -> None:
        if tag == "tr" and self._row is not None:
            self.rows.append((self._cls, self._row))
            self._row = None
        if tag == "div" and self._in_verdict:
            self._in_verdict = 0

    def handle_data(self, data: str) -> None:
        if self._row is not None and self._row:
            self._row[-1] += data
        if self._in_verdict:
            self.verdict += data


def parse(path: Path) -> Rows:
    p = Rows()
    p.feed(path.read_text(encoding="utf-8"))
    return p


VIDEO_FPS = 5.0  # the fixture's video: frames at t = 0, 0.2, ... 12 s of the run


@pytest.fixture(scope="session")  # built once a worker: xdist interleaves modules
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of runs: arm-pid with its video (passes), and arm-pid held to an impossible bound (fails)."""
    root = tmp_path_factory.mktemp("runs")
    # the video at 5 fps: a real one (its poster, its element on the page) for a sixth of the frames
    for name, overrides, video in (("ok", [f"video.fps={VIDEO_FPS}"], True),
                                   ("bad", ["seed=3", "success.0.max=1e-6"], False)):
        out = root / name
        out.mkdir()
        runner.execute(load("arm-pid", overrides), out, video=video)
    return root


def test_units_come_from_metric_names():
    assert unit_of("brick_target_error_m") == ("m", "Lengths")
    assert unit_of("release_speed_m_s") == ("m/s", "Speeds")
    assert unit_of("peak_torque_left_s1_Nm") == ("N·m", "Torques")
    assert unit_of("normal_force_mean_N") == ("N", "Forces")
    assert unit_of("row_1_q0_itae_rad_s2")[0] == "rad·s²"
    assert unit_of("drops") == ("", "Counts, flags and outcomes")
    assert fmt_value(0.0123456, "m") == "0.01235 m"
    assert fmt_value(True) == "yes" and fmt_value(None) == "not measured" and fmt_value(3.5, "°") == "3.5°"


def test_markdown_tables_become_html_tables_and_text_is_escaped():
    out = markdown_to_html("| a | b |\n|---|---|\n| 1 | **no: <x>** |\ntext & more `k_m`")
    assert "<th>a</th><th>b</th>" in out and "<td>1</td><td><strong>no: &lt;x&gt;</strong></td>" in out
    assert "<p>text &amp; more <code>k_m</code></p>" in out


def test_report_rows_are_the_criteria_as_judged(runs):
    for name in ("ok", "bad"):
        folder = runs / name
        run = json.loads((folder / "run.json").read_text())
        metrics = json.loads((folder / "metrics.json").read_text())
        page = parse(folder / "report.html")
        rows = [cells for cls, cells in page.rows if cls in ("held", "broken") and len(cells) == 5]
        assert [r[0] for r in rows] == [c["metric"] for c in run["criteria"]]
        for cells, c in zip(rows, run["criteria"]):
            v = metrics.get(c["metric"])  # judged again here, by plain comparisons
            held = v is not None and (c["min"] is None or v >= c["min"]) and (c["max"] is None or v <= c["max"]) \
                and (c["equals"] is None or bool(v) == c["equals"])
            assert c["held"] == held and cells[3].endswith("held") and ("not held" in cells[3]) == (not held)
            assert cells[4] == c["why"]
        assert metrics["success"] == all(c["held"] for c in run["criteria"])


def test_failed_run_shows_its_reason_at_the_top(runs):
    page = parse(runs / "bad" / "report.html")
    metrics = json.loads((runs / "bad" / "metrics.json").read_text())
    assert page.first_block == "verdict", "the verdict is the first block of the page"
    assert page.verdict.startswith("FAILED") and metrics["reason"] in page.verdict
    assert "max_target_error_m" in metrics["reason"]


def test_run_record_keeps_the_file_as_run_and_versions(runs):
    folder = runs / "bad"
    text = (folder / "scenario.toml").read_text()
    assert text.startswith("# run with --set seed=3\n# run with --set success.0.max=1e-6\n")
    assert text.endswith(Path(json.loads((folder / "run.json").read_text())["scenario_file"]).read_text())
    run = json.loads((folder / "run.json").read_text())
    assert run["overrides"] == ["seed=3", "success.0.max=1e-6"]
    assert {"dezniro", "mujoco", "numpy", "python"} <= set(run["versions"])
    assert "<code>arm-targets</code>" in (folder / "report.html").read_text()


def test_poster_is_the_videos_last_frame(runs):
    poster = iio.imread(runs / "ok" / "poster.png")
    frames = list(iio.imiter(runs / "ok" / "video.mp4", plugin="FFMPEG"))
    last = frames[-1]
    assert poster.shape == last.shape
    # x264 is lossy: the decoded frame is close to the rendered one, a different frame is not
    assert np.abs(poster.astype(int) - last.astype(int)).mean() < 3.0
    assert np.abs(poster.astype(int) - frames[0].astype(int)).mean() > np.abs(poster.astype(int) - last).mean()


def test_index_lists_every_run_newest_first_with_thumbnails(runs):
    text = (runs / "index.html").read_text()
    assert text.index("bad/report.html") < text.index("ok/report.html"), "bad finished last: it comes first"
    assert "ok/poster.png" in text, "a run with a video shows its last frame"
    assert "bad/joint_error.svg" in text or "bad/ee_error.svg" in text, "a run without one shows a plot"


def test_an_index_html_that_is_not_ours_is_left_alone(tmp_path):
    (tmp_path / "index.html").write_text("<html>my notes</html>")
    assert write_index(tmp_path) is None
    assert (tmp_path / "index.html").read_text() == "<html>my notes</html>"


def test_a_folder_of_runs_lists_them_in_its_report(runs, tmp_path):
    parent = tmp_path / "sweep"
    parent.mkdir()
    (parent / "metrics.json").write_text(json.dumps({"scenario": "sweep", "success": True, "rows": 2}))
    (parent / "summary.md").write_text("| run | verdict |\n|---|---|\n| ok | succeeded |\n")
    for name in ("ok", "bad"):
        target = parent / name
        target.mkdir()
        for f in (runs / name).iterdir():
            (target / f.name).write_bytes(f.read_bytes())
    text = write_report(parent).read_text()
    assert "ok/report.html" in text and "bad/report.html" in text and "<td>succeeded</td>" in text


def test_interrupted_run_has_a_report_with_the_reason(tmp_path, monkeypatch):
    from dezniro.tasks.arm import ArmTargetsTask

    def interrupted(self, params, state, log, baselines=()):  # Ctrl-C while the run is measured
        raise KeyboardInterrupt

    monkeypatch.setattr(ArmTargetsTask, "measure", interrupted)
    report = runner.execute(load("arm-pid"), tmp_path, video=False)
    assert report.exit_code == runner.EXIT_INTERRUPTED
    assert "interrupted by the user" in parse(tmp_path / "report.html").verdict


@needs_chromium
def test_report_in_a_real_browser(runs, tmp_path):
    folder = runs / "ok"
    run = json.loads((folder / "run.json").read_text())
    with Browser() as b:
        url = (folder / "report.html").resolve().as_uri()
        b.open(url)
        assert b.evaluate("document.getElementById('verdict').innerText").startswith("succeeded")
        rows = b.evaluate("Array.from(document.querySelectorAll('table.criteria tbody tr'))"
                          ".map(r => Array.from(r.cells).map(c => c.innerText))")
        assert [r[0] for r in rows] == [c["metric"] for c in run["criteria"]]
        assert all(r[3].strip() == "✓ held" for r in rows)
        video = b.evaluate("new Promise(ok => { const v = document.getElementById('video');"
                           " const done = () => ok([v.readyState, v.duration, v.videoWidth]);"
                           " if (v.readyState >= 1) done(); else { v.onloadedmetadata = done;"
                           " v.onerror = () => ok([v.readyState, -1, v.error.code]); } })", await_promise=True)
        assert video[0] >= 1 and video[2] == 640, f"the video loads: {video}"
        assert abs(video[1] - run["sim_time_s"]) <= 1.0 / VIDEO_FPS + 1e-6, "as long as the run, to a frame"
        images = b.evaluate("Promise.all(Array.from(document.images).map(i => i.decode().then("
                            "() => [i.getAttribute('src'), i.naturalWidth, i.naturalHeight],"
                            " () => [i.getAttribute('src'), 0, 0])))", await_promise=True)
        plots = sorted(p.name for p in folder.glob("*.svg"))
        assert sorted(i[0] for i in images) == plots
        assert all(w > 0 and h > 0 for _, w, h in images), images
        shot = iio.imread(b.screenshot())
        assert shot.shape[0] > 900 and shot[..., :3].std() > 20.0, "the screenshot is not blank"
        (tmp_path / "report.png").write_bytes(b.screenshot())

        b.open((runs / "index.html").resolve().as_uri())
        thumbs = b.evaluate("Promise.all(Array.from(document.images).map(i => i.decode().then("
                            "() => i.naturalWidth, () => 0)))", await_promise=True)
        assert len(thumbs) == 2 and min(thumbs) > 0
        href = b.evaluate("document.querySelector('a[href=\"ok/report.html\"]').href")
        b.open(href)  # the link leads to the run's page
        assert b.evaluate("document.title").startswith("arm-pid: succeeded")


def test_a_folder_of_runs_that_cannot_be_written_still_gets_the_run(tmp_path, monkeypatch):
    import dezniro.runner as runner_module

    def refuse(root):
        raise PermissionError(13, "Permission denied", str(root / "index.html"))

    monkeypatch.setattr(runner_module, "write_index", refuse)
    report = runner.execute(load("plan-prm"), tmp_path, video=False)
    assert report.exit_code == 0 and (tmp_path / "report.html").is_file() and (tmp_path / "metrics.json").is_file()
