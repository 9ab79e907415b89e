"""The report (results/index.html) in a real browser: Debian's headless Chromium opens the page
the stages make from the shipped reference runs; every image loads, the page logs nothing to
its console, and the verdict table has one row per statement of the paper (issue 23). A
broken page is caught by the same checks (the negative control). The screenshot stays under
the test's folder."""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from stages import paper_bed, report
from stages.allrun import StageContext

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed "
                                                         "(tools/setup.sh installs it)")


def _browse(page: Path, screenshot: Path) -> tuple[str, str]:
    """(the DOM after the page's load event, the browser's log) from headless Chromium."""
    common = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
              "--disable-dev-shm-usage", "--no-first-run", "--disable-extensions",
              f"--user-data-dir={screenshot.parent / 'profile'}"]
    done = subprocess.run(common + ["--enable-logging=stderr", "--v=0",
                                    "--virtual-time-budget=10000", "--dump-dom",
                                    page.as_uri()], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    shot = subprocess.run(common + [f"--screenshot={screenshot}", "--window-size=1280,2400",
                                    page.as_uri()], capture_output=True, text=True, timeout=120)
    assert shot.returncode == 0 and screenshot.is_file(), shot.stderr[-2000:]
    return done.stdout, done.stderr


def _console(log: str) -> list[str]:
    return [line for line in log.splitlines() if ":CONSOLE" in line]


def _images(dom: str) -> tuple[int, int]:
    found = re.search(r'data-images="(\d+)/(\d+)"', dom)
    assert found, "the page's load check did not run"
    return int(found.group(1)), int(found.group(2))


def test_the_report_opens_in_a_browser_with_every_image_and_a_row_per_statement(tmp_path):
    results = tmp_path / "results"
    context = StageContext("coupled_bed", results / "coupled_bed", results, False)
    context.directory.mkdir(parents=True)
    section = "## coupled_bed\n\n" + "\n".join(paper_bed.section(context))
    page = report.write_report(results, [("coupled_bed", section)])
    dom, log = _browse(page, tmp_path / "report.png")
    loaded, images = _images(dom)
    assert images >= 9 and loaded == images  # every chart of the paper figures
    assert _console(log) == []
    statements = report.verdict_rows(results)
    assert len(statements) >= 30
    table = dom[dom.index('id="verdicts"'):dom.index("</table>", dom.index('id="verdicts"'))]
    assert table.count("<tr") - 1 == len(statements)  # a row per statement, the header aside
    for anchor in {row["anchor"] for row in statements}:  # each row links to its figure
        assert f'id="{anchor}"' in dom
    # each row's CPU: that of the points it rests on, a number of seconds
    cpu = re.findall(r"<td>([^<]*)</td></tr>", table)
    assert len(cpu) == len(statements) and all(value.isdigit() for value in cpu), cpu
    assert all(row["points_cpu"] > 0 for row in statements)


def test_a_broken_page_fails_the_same_checks(tmp_path):
    """The negative control: a missing image and a script error are seen."""
    page = tmp_path / "broken.html"
    text = report.write_report(tmp_path, [("x", "![gone](missing.png)\n")]).read_text()
    page.write_text(text.replace("</body>", "<script>undefinedFunction();</script></body>"))
    dom, log = _browse(page, tmp_path / "broken.png")
    assert _images(dom) == (0, 1)
    assert _console(log), log[-2000:]
