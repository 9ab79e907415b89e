"""results/summary.md, the plain-text digest (issue 23): under 15 kB with the paper section of
the shipped reference runs, the verdicts in one table (a row per statement, as the report's),
every section's tables as CSV beside it, and a refusal to replace a tables/ folder the project
did not make."""
import csv

import pytest

from pyutils.io import FolderNotOurs
from stages import paper_bed, report
from stages.allrun import StageContext


@pytest.fixture(scope="module")
def paper_section(tmp_path_factory):
    results = tmp_path_factory.mktemp("results")
    context = StageContext("coupled_bed", results / "coupled_bed", results, False)
    context.directory.mkdir(parents=True)
    return results, "## coupled_bed\n\n_quick mode, 1.0 s wall time_\n\n" + "\n".join(
        paper_bed.section(context))


def test_the_summary_is_short_and_its_tables_are_csv(paper_section):
    results, section = paper_section
    other = ("## parscale\n\n_quick mode, 2.0 s wall time_\n\nAn intro. More.\n\n### Speed\n\n"
             "The fastest scheme wins. Then more.\n\n| scheme | time [s] |\n|---|---:|\n"
             "| bdf2 | 1.5 |\n| cvode | 2.5 |\n")
    path = report.plain_summary(results, [("parscale", other), ("coupled_bed", section)])
    text = path.read_text()
    assert path.stat().st_size <= report.SUMMARY_LIMIT_BYTES  # measured 9-10 kB
    assert "[index.html](index.html)" in text
    rows = report.verdict_rows(results)
    table = text[text.index("| figure | ours | verdict |"):].split("\n\n")[0].split("\n")
    assert len(table) - 2 == len(rows) >= 30
    assert "- **Speed**: The fastest scheme wins." in text and "An intro." in text
    tables = sorted((results / "tables").glob("*.csv"))
    expected = report.section_tables("parscale", other) | report.section_tables(
        "coupled_bed", section)
    assert [p.name for p in tables] == sorted(expected) and len(tables) > 15
    with open(results / "tables" / "parscale-01-speed.csv", newline="") as handle:
        assert list(csv.reader(handle)) == [["scheme", "time [s]"], ["bdf2", "1.5"],
                                            ["cvode", "2.5"]]
    assert "| bdf2 | 1.5 |" not in text  # the table is in its CSV (and the report)


def test_a_tables_folder_of_a_user_is_left_alone(tmp_path):
    mine = tmp_path / "tables"
    mine.mkdir()
    (mine / "notes.csv").write_text("mine\n")
    with pytest.raises(FolderNotOurs):
        report.plain_summary(tmp_path, [("x", "## x\n\n| a |\n|---|\n| 1 |\n")])
    assert [p.name for p in mine.iterdir()] == ["notes.csv"]
    assert not (tmp_path / "summary.md").exists()
