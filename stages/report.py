"""``results/index.html``: the report a reader can look at, made from the stages' own results.

One page (with the images beside it in ``results/``, no network): up front, a verdict table
with one row per statement of the paper (figure, the paper's sentence, our number, verdict,
robustness, CPU of its grid), each row linked to its figure; then every stage's section as the
summary holds it (tables, charts). ``results/summary.md`` (:func:`plain_summary`) stays the
plain-text summary, under 15 kB: the verdicts in one short table, the sections with their long
tables as CSV files beside it (``results/tables/``), and a link here.

Made by :func:`write_report` from what the stages wrote (their ``section.md``, checked by
:func:`stages.allrun.checked_section`, and the paper figures' ``paper_bed.json``), like the
summary: nothing is recomputed. Markdown becomes HTML through markdown-it-py (CommonMark and
its tables), not by hand.
"""
from __future__ import annotations

import csv
import html
import io
import json
from pathlib import Path

from markdown_it import MarkdownIt

from pyutils.io import atomic_folder, write_text_atomic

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
    "5 g*": "Fig. 5 a: \"Pe = 0.01, Bi = 10^-4, g* = 1500\" (g* of Eq. 36 adjusted to the "
            "profile; within a factor 2)",
    "6 g*": "Fig. 6 a: \"Pe = 100, Bi = 2, g* = 0.5\" (g* of Eq. 36 adjusted to the profile; "
            "within a factor 2)",
}
#: the anchor of each figure's section (markdown-it gives headings none: added here)
FIGURE_ANCHORS = {"12": "fig12", "14": "fig14", "9a": "fig9a", "5": "fig56", "6": "fig56"}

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
             "verdict": record["verdict"], "robustness": record["robustness"], "cpu": total,
             "points_cpu": record.get("points_cpu")}
            for record in data.get("statements", [])
            if not record["verdict"].startswith("too few")]  # not a verdict: no onset to judge


def verdict_kind(verdict: str) -> str:
    """"agrees", "differs" (with any qualifier) or "other" (unresolved, no trend to judge)."""
    return "agrees" if verdict == "agrees" else \
        "differs" if verdict.startswith("differs") else "other"


def _verdict_table(rows: list[dict]) -> str:
    if not rows:
        return "<p>No paper figures were made yet (run <code>./Allrun coupled_bed</code>).</p>"
    cells = ["<table id=\"verdicts\"><thead><tr><th>figure</th><th>the paper</th><th>ours"
             "</th><th>verdict</th><th>robustness</th><th>CPU [s]</th></tr></thead><tbody>"]
    for row in rows:
        kind = verdict_kind(row["verdict"])
        cells.append(f"<tr class=\"{kind}\"><td><a href=\"#{row['anchor']}\">"
                     f"{html.escape(row['figure'])}</a></td>"
                     f"<td>{html.escape(row['sentence'])}</td><td>{html.escape(row['ours'])}"
                     f"</td><td>{html.escape(row['verdict'])}</td>"
                     f"<td>{html.escape(str(row['robustness']))}</td>"
                     f"<td>{_seconds(row.get('points_cpu'))}</td></tr>")
    cells.append("</tbody></table>")
    cpu = rows[0]["cpu"]
    cells.append(f"<p>{len(rows)} statements; the paper figures' points cost {cpu:.0f} s of "
                 f"CPU in all (per grid: the CPU table of the paper section below). A row's "
                 f"CPU is that of the points it rests on (a point on a shared trajectory counts "
                 f"its share).</p>")
    return "\n".join(cells)


def _seconds(value) -> str:
    return "-" if value is None else f"{float(value):.0f}"


def _anchored(text: str) -> str:
    """The figure headings of the paper section get the anchors the verdict rows link to."""
    for heading, anchor in (("<h4>Fig. 12:", "fig12"), ("<h4>Fig. 14:", "fig14"),
                            ("<h4>Fig. 15b:", "fig15b"), ("<h4>Figs. 5, 6:", "fig56"),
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


# ------------------------------------------------------------------ the plain-text summary
#: the summary's size limit (issue 23): the report and the sections hold the rest
SUMMARY_LIMIT_BYTES = 15_000
#: the longest first sentence a subsection keeps in the summary
_LEAD_CHARACTERS = 150


def _slug(text: str, limit: int = 40) -> str:
    slug = "".join(c if c.isalnum() else "-" for c in text.lower())
    return "-".join(part for part in slug.split("-") if part)[:limit].strip("-") or "table"


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def section_tables(stage: str, markdown: str) -> dict[str, list[list[str]]]:
    """Every Markdown table of a section as rows of cells (header first), by the CSV name it
    gets: ``<stage>-<nn>-<its heading>.csv``."""
    tables, heading, lines, position = {}, stage, markdown.split("\n"), 0
    while position < len(lines):
        line = lines[position]
        if line.startswith("#"):
            heading = line.lstrip("#").strip()
        if not line.startswith("|"):
            position += 1
            continue
        end = position
        while end < len(lines) and lines[end].startswith("|"):
            end += 1
        block, position = lines[position:end], end
        name = f"{stage}-{len(tables) + 1:02d}-{_slug(heading)}.csv"
        tables[name] = [_cells(block[0])] + [_cells(row) for row in block[2:]]
    return tables


def _lead(paragraphs: list[str]) -> str:
    """The first sentence of a subsection's first paragraph of prose (no table, no image)."""
    for paragraph in paragraphs:
        text = " ".join(paragraph.split())
        if not text or text.startswith(("|", "![", "#")):
            continue
        end = text.find(". ")
        sentence = text if end < 0 else text[:end + 1]
        return sentence if len(sentence) <= _LEAD_CHARACTERS else \
            sentence[:_LEAD_CHARACTERS].rsplit(" ", 1)[0] + " ..."
    return ""


def _digest(stage: str, markdown: str, tables: list[str]) -> list[str]:
    """A stage's section in a few lines: its heading and mode line, one line per subsection
    (heading and lead sentence), and where the whole of it is."""
    blocks = [block.strip() for block in markdown.split("\n\n")]
    heading = next((b for b in blocks if b.startswith("## ")), f"## {stage}")
    mode = next((b for b in blocks if b.startswith("_") and "mode" in b), "")
    warnings = [b for b in blocks if b.startswith("**") and ":**" in b]
    out = [heading.split("\n")[0], ""] + ([mode, ""] if mode else []) + warnings
    first = next((i for i, b in enumerate(blocks) if b.startswith("###")), len(blocks))
    intro = _lead([b for b in blocks[:first] if b not in (heading, mode, *warnings)
                   and not b.startswith("_")])
    out += [intro, ""] if intro else []
    subsections, current = [], None
    for block in blocks:
        if block.startswith("###"):
            current = [block.split("\n")[0].lstrip("#").strip(), ["\n".join(
                block.split("\n")[1:])]]
            subsections.append(current)
        elif current is not None:
            current[1].append(block)
    for title, paragraphs in subsections:
        lead = _lead(paragraphs)
        out.append(f"- **{title}**" + (f": {lead}" if lead else ""))
    where = [f"[{stage}/section.md]({stage}/section.md)",
             f"[the report](index.html#stage-{stage})"]
    if tables:
        where.append(f"{len(tables)} tables as CSV (`tables/{stage}-*.csv`)")
    return out + ["", "Whole section: " + ", ".join(where) + ".", ""]


def plain_summary(results: Path, sections: list[tuple[str, str]]) -> Path:
    """``results/summary.md``, the plain-text summary (under :data:`SUMMARY_LIMIT_BYTES`): the
    paper verdicts as one short table, then each stage in a few lines (its subsections, lead
    sentences, and where the whole is); every table of every section as CSV beside it
    (``results/tables/``, written whole or not at all). The charts, the paper's sentences and
    the full sections are in ``index.html`` (and each stage's ``section.md``)."""
    rows = verdict_rows(results)
    parts = ["# Results", "",
             "Regenerated by `./Allrun`. The report to look at, with the charts, the paper's "
             "sentences, the structure of every bed point and every table: "
             "[index.html](index.html); this file is its plain-text digest, and the tables "
             "are CSV files in `tables/`.", ""]
    if rows:
        counts = {}
        for row in rows:
            key = verdict_kind(row["verdict"])
            counts[key] = counts.get(key, 0) + 1
        parts += ["## Does it reproduce the paper?", "",
                  f"{len(rows)} statements of the paper tested: {counts.get('agrees', 0)} "
                  f"agree, {counts.get('differs', 0)} differ, {counts.get('other', 0)} are "
                  "otherwise (unresolved onsets, no trend to compare); the sentences and how "
                  "robust each verdict is: the report's first table.", "",
                  "| figure | ours | verdict |", "|---|---|---|"]
        parts += [f"| {row['figure']} | {row['ours']} | {row['verdict']} |" for row in rows]
        parts.append("")
    tables: dict[str, list[list[str]]] = {}
    for name, markdown in sections:
        mine = section_tables(name, markdown)
        tables.update(mine)
        parts += _digest(name, markdown, list(mine))
    with atomic_folder(results / "tables", force=True) as folder:
        for name, table in tables.items():
            buffer = io.StringIO()
            csv.writer(buffer, lineterminator="\n").writerows(table)
            (folder / name).write_text(buffer.getvalue())
    return write_text_atomic(results / "summary.md", "\n".join(parts))
