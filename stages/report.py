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
import math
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
    """One row per statement of the paper tested by the paper figures (paper_bed.json): the
    figure, the sentence, our number, the verdict, its robustness, the CPU of its grid."""
    path = results / PAPER_JSON
    if not path.is_file():
        return []
    data = json.loads(path.read_text())
    rows = []
    for item in data.get("fig12", {}).values():
        if "verdict" not in item or item["verdict"].startswith("too few"):
            continue
        onset = item.get("onset_biot")
        ours = f"onset Bi {onset:.2g}" if isinstance(onset, (int, float)) and \
            math.isfinite(onset) else f"fall {item['fall']:.2g} over the Bi run"
        statement = {0.01: "12 onset Pe 0.01", 100.0: "12 onset Pe 100"}.get(
            item["peclet"], "12 onset Pe 1")
        rows.append({"figure": f"12{item['panel']}", "anchor": "fig12",
                     "sentence": SENTENCES[statement],
                     "ours": f"phi {item['phi']:g}, gamma_dot {item['gamma_dot']:g}: {ours}",
                     "verdict": item["verdict"], "robustness": item.get("robustness", "-")})
    for item in data.get("fig14", {}).values():
        if "verdict" not in item:
            continue
        statement = "14 low Bi" if item["biot"] <= 0.1 else \
            "14 Bi 25" if item["panel"] == "a" and item["biot"] == 25.0 else "14 high Bi"
        rows.append({"figure": f"14{item['panel']}", "anchor": "fig14",
                     "sentence": SENTENCES[statement],
                     "ours": f"phi {item['phi']:g}, gamma_dot {item['gamma_dot']:g}, Bi "
                             f"{item['biot']:g}: Pe 100 / 0.01 = {item['ratio']:.3g} ± "
                             f"{item['ratio_error']:.2g}",
                     "verdict": item["verdict"], "robustness": item.get("robustness", "-")})
    for key, found in data.get("area_law", {}).get("slopes", {}).items():
        law, biot, decade = key.split("/")
        if biot != "0.0001" or not decade.startswith("0.0001"):
            continue
        close = abs(found["slope"] - 2.0) <= 2 * found["standard_error"]
        rows.append({"figure": "9a", "anchor": "fig9a", "sentence": SENTENCES["9a slope"],
                     "ours": f"{'Eq. 10' if law == 'sqrt_area' else 'G ~ A_co'}, Bi 1e-4, "
                             f"gamma_dot {decade}: slope {found['slope']:.2f} ± "
                             f"{found['standard_error']:.2f}",
                     "verdict": "agrees" if close else "differs",
                     "robustness": "within 2 s.e. of 2"})
    for key, item in data.get("fig15b", {}).get("peclet", {}).items():
        phi, gamma = key.split("/")
        rows.append({"figure": "15b", "anchor": "fig15b", "sentence": SENTENCES["15b Pe 100"],
                     "ours": f"phi {phi}, gamma_dot {gamma}: q_cond(Bi 2, Pe 100) / "
                             f"q_cond(Bi 1e-4) = {item['ratio']:.2f}",
                     "verdict": item["verdict"], "robustness": "-"})
    total = sum(float(row.get("cpu_s", 0.0)) for row in data.get("rows", []))
    for row in rows:
        row["cpu"] = total
    return rows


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
