"""``results/index.html``: the report a reader can look at, made from the stages' own results.

One page (with the images beside it in ``results/``, no network): up front, a verdict table
with one row per statement of the paper (figure, the paper's sentence, our number, verdict,
robustness, CPU of its grid), each row linked to its figure; then every stage's section as the
summary holds it (tables, charts). ``results/summary.md`` stays the plain-text summary and
links here.

Made by :func:`write_report` from what the stages wrote (their ``section.md``, checked by
:func:`stages.allrun.checked_section`, and the paper figures' ``paper_bed.json``), like the
summary: nothing is recomputed. Markdown becomes HTML through markdown-it-py (CommonMark and
its tables), not by hand.
"""
from __future__ import annotations

import html
import json
from pathlib import Path

from markdown_it import MarkdownIt

from pyutils.io import write_text_atomic

#: where the paper figures' numbers are, under results/
PAPER_JSON = Path("coupled_bed") / "paper_bed" / "paper_bed.json"
#: the paper's sentences the verdict table tests (Forgber et al. 2017, Sect. 4)
SENTENCES = {
    "12 onset Pe 0.01": "\"For Pe = 0.01 this point is Bi ≈ 10^-2\" (Fig. 12 a, b)",
    "12 onset Pe 100": "\"while for Pe = 100 this point is located at Bi ≈ 1\" (Fig. 12 c, d)",
    "12 onset Pe 1": "\"This trend is also seen for other Peclet numbers\" (Fig. 12 e, f: "
                     "between the onsets at Pe 0.01 and 100)",
    "14 low Bi": "\"a change in the Peclet number has very little influence on the conductive "
                 "heat flux for situations characterized by low Biot numbers (e.g., Bi ≤ 0.1)\"",
    "14 Bi 25": "\"in some cases (e.g., Fig. 14, panel a, Bi = 25) we observe changes up to "
                "three orders of magnitude\"",
    "14 high Bi": "\"the dimensionless heat flux for higher Biot numbers strongly depends on the "
                  "Peclet number\"",
    "9a slope": "\"a constant slope of two\" (Fig. 9 a, q_cond against gamma_dot)",
    "15b Pe 100": "\"considering the data for Pe = 100 (i.e., Pi = 50) we observe that "
                  "conductive heat fluxes are still of comparable magnitude to that observed "
                  "for Bi = 10^-4\" (Fig. 15 b; within a factor 2)",
}
#: the anchor of each figure's section (markdown-it gives headings none: added here)
FIGURE_ANCHORS = {"12": "fig12", "14": "fig14", "9a": "fig9a"}

_STYLE = """
body { font-family: sans-serif; max-width: 1250px; margin: 1em auto; padding: 0 1em;
       color: #222; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 2px 6px; vertical-align: top; }
th { background: #eee; }
img { max-width: 100%; border: 1px solid #ddd; }
.agrees { background: #e3f4e1; } .differs { background: #fbe3e1; }
.other { background: #f4f1e1; }
section.stage { border-top: 2px solid #888; margin-top: 2em; }
"""
#: on load, the page records in its body whether every image loaded (what the browser test
#: reads; a reader sees nothing of it)
_CHECK = """
window.addEventListener("load", function () {
  var images = Array.prototype.slice.call(document.images);
  var loaded = images.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute("data-images", loaded.length + "/" + images.length);
});
"""


def verdict_rows(results: Path) -> list[dict]:
    """One row per statement of the paper tested by the paper figures: the records of
    :func:`stages.paper_bed.statements` in paper_bed.json (the figure, our number, the
    verdict, its robustness) with the paper's sentence; ``cpu``: the figures' points in all."""
    path = results / PAPER_JSON
    if not path.is_file():
        return []
    data = json.loads(path.read_text())
    total = sum(float(row.get("cpu_s", 0.0)) for row in data.get("rows", []))
    return [{"figure": record["figure"], "anchor": record["anchor"],
             "sentence": SENTENCES[record["statement"]],
             "ours": f"phi {record['phi']:g}, gamma_dot {record['gamma_dot']:g}, "
                     f"{record['condition']}: {record['ours']}",
             "verdict": record["verdict"], "robustness": record["robustness"], "cpu": total}
            for record in data.get("statements", [])
            if not record["verdict"].startswith("too few")]  # not a verdict: no onset to judge


def _verdict_table(rows: list[dict]) -> str:
    if not rows:
        return "<p>No paper figures were made yet (run <code>./Allrun coupled_bed</code>).</p>"
    cells = ["<table id=\"verdicts\"><thead><tr><th>figure</th><th>the paper</th><th>ours"
             "</th><th>verdict</th><th>robustness</th></tr></thead><tbody>"]
    for row in rows:
        kind = "agrees" if row["verdict"] == "agrees" else \
            "differs" if row["verdict"].startswith("differs") else "other"
        cells.append(f"<tr class=\"{kind}\"><td><a href=\"#{row['anchor']}\">"
                     f"{html.escape(row['figure'])}</a></td>"
                     f"<td>{html.escape(row['sentence'])}</td><td>{html.escape(row['ours'])}"
                     f"</td><td>{html.escape(row['verdict'])}</td>"
                     f"<td>{html.escape(str(row['robustness']))}</td></tr>")
    cells.append("</tbody></table>")
    cpu = rows[0]["cpu"]
    cells.append(f"<p>{len(rows)} statements; the paper figures' points cost {cpu:.0f} s of "
                 f"CPU in all (per grid: the CPU table of the paper section below).</p>")
    return "\n".join(cells)


def _anchored(text: str) -> str:
    """The figure headings of the paper section get the anchors the verdict rows link to."""
    for heading, anchor in (("<h4>Fig. 12:", "fig12"), ("<h4>Fig. 14:", "fig14"),
                            ("<h4>Fig. 15b:", "fig15b"),
                            ("<h4>Fig. 9a&#x27;s slope two", "fig9a"),
                            ("<h4>Fig. 9a's slope two", "fig9a")):
        text = text.replace(heading, heading.replace("<h4>", f"<h4 id=\"{anchor}\">"), 1)
    return text


def write_report(results: Path, sections: list[tuple[str, str]]) -> Path:
    """``results/index.html`` from ``sections`` ((stage, its section's Markdown), in stage
    order) and the paper figures' verdicts; image links are relative to ``results``."""
    renderer = MarkdownIt("commonmark", {"html": False}).enable("table")
    body = ["<h1>Heat transfer in sheared particle beds: the results</h1>",
            "<p>Made by <code>./Allrun</code> from the stages' own results (the plain text: "
            "<a href=\"summary.md\">summary.md</a>).</p>",
            "<h2>Does it reproduce the paper? One row per statement</h2>",
            _verdict_table(verdict_rows(results))]
    for name, markdown in sections:
        body.append(f"<section class=\"stage\" id=\"stage-{html.escape(name)}\">"
                    f"{_anchored(renderer.render(markdown))}</section>")
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<title>particlebed-heat results</title>"
            f"<style>{_STYLE}</style><script>{_CHECK}</script></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")
    return write_text_atomic(results / "index.html", page)
