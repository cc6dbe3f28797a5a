"""`make demo` and its HTML report: the markdown-to-page converter (pictures inline, nothing fetched), the page
rendered by Debian's headless Chromium with every picture loaded, and the fast demo end to end on real YADE."""
import re
import shutil
import subprocess
import time

import pytest

from conftest import requires_yade
from seeddem import PROJECT_ROOT
from seeddem import demo
from seeddem.reports.html import to_html

PNG = PROJECT_ROOT / "geometry" / "report" / "paper1_fit4.png"
CHROMIUM = shutil.which("chromium")


def render(page, tmp_path):
    """Chromium's DOM of the page after load, and a screenshot beside it."""
    assert CHROMIUM, "chromium is not installed: `make setup-test` installs it"
    args = [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--virtual-time-budget=5000"]
    dom = subprocess.run(args + ["--dump-dom", page.resolve().as_uri()], capture_output=True, text=True,
                         timeout=120).stdout
    shot = tmp_path / (page.stem + ".png")
    subprocess.run(args + ["--window-size=1200,2400", f"--screenshot={shot}", page.resolve().as_uri()],
                   capture_output=True, timeout=120)
    return dom, shot


def test_markdown_becomes_one_self_contained_page(tmp_path):
    md = (f"# Title\n\nSome **bold** and `code` and a [link](https://example.org).\n\n"
          f"| a | b |\n|---|---|\n| 1 | x < y |\n\n- one\n- two\n  continued\n\n"
          f"![pile]({PNG})\n\n![gone](nowhere.png)\n\n```\nmake demo\n```\n")
    page = to_html(md, tmp_path)
    assert "<h1>Title</h1>" in page and "<strong>bold</strong>" in page and "<code>code</code>" in page
    assert "<td>x &lt; y</td>" in page and "<li>two continued</li>" in page
    assert page.count('src="data:image/png;base64,') == 1               # inline: nothing to fetch
    assert "missing picture: nowhere.png" in page                       # named, not dropped
    assert "<pre><code>make demo</code></pre>" in page
    assert not re.search(r'src="(?!data:)', page)


def test_chromium_renders_the_page_with_every_picture_loaded(tmp_path):
    page = tmp_path / "report.html"
    page.write_text(to_html(f"# Demo\n\n![a]({PNG})\n\n![b]({PNG})\n", tmp_path))
    dom, shot = render(page, tmp_path)
    assert 'data-images="2 loaded of 2"' in dom, dom[:500]
    assert shot.stat().st_size > 10_000


@requires_yade
@pytest.mark.slow
def test_the_fast_demo_runs_end_to_end_and_its_page_renders(tmp_path, capsys):
    t0 = time.time()
    assert demo.main(["--out", str(tmp_path / "demo")]) == 0
    wall = time.time() - t0
    err = capsys.readouterr().err
    assert err.splitlines()[0].startswith("demo: expected duration about")      # said before anything runs
    md = (tmp_path / "demo" / "report.md").read_text()
    for heading in ("## 1. Seed models", "## 2. The papers' own tables", "## 3. Cylinder lift at `smoke`",
                    "### At the archived tiers", "## 4. Fluted-wheel seed meter at `smoke`",
                    "### Paper 2's speed sweep from the archives",
                    "## 5. Sim-to-real gap diagnosis"):
        assert heading in md, heading
    dom, shot = render(tmp_path / "demo" / "report.html", tmp_path)
    m = re.search(r'data-images="(\d+) loaded of (\d+)"', dom)
    assert m and m.group(1) == m.group(2) and int(m.group(2)) >= 5, m and m.group(0)
    assert "missing picture" not in dom
    print(f"fast demo: {wall:.0f} s; screenshot {shot}")


def test_the_quoted_gap_summary_keeps_its_links(tmp_path):
    """The archived summary links its reports relative to itself; quoted in the demo's report they are
    relative to the demo's directory (absolute, web and in-page links untouched)."""
    src, out = tmp_path / "archive" / "gap-quick" / "report", tmp_path / "results" / "demo"
    (src / "physical").mkdir(parents=True)
    (src / "physical" / "report.md").write_text("# split\n")
    md = "Report: [physical/report.md](physical/report.md); [w](https://example.org) [a](/abs) [h](#top)"
    line, = demo._relink(md, src, out)
    target = line.split("](")[1].split(")")[0]
    assert (out / target).resolve() == (src / "physical" / "report.md").resolve()
    assert "[w](https://example.org) [a](/abs) [h](#top)" in line
