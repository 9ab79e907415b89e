"""pyutils.cli: the exit-code convention (2 refused, 1 solver failed, 130 interrupted) and
plain numbers in messages; every argument parser of the project refuses abbreviations."""
import ast
from pathlib import Path

import numpy as np
import pytest

from pyutils.cli import main_wrapper
from pyutils.validation import plain

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("error, code, message", [
    (ValueError("biot = -1 is outside the allowed range [0, 25]"), 2,
     "prog: error: biot = -1 is outside the allowed range [0, 25]"),
    (RuntimeError("chtMultiRegionFoam at time step 0.5: diverged"), 1,
     "prog: error: chtMultiRegionFoam at time step 0.5: diverged"),
    (KeyboardInterrupt(), 130, "prog: interrupted (Ctrl-C); finished results are kept"),
])
def test_exit_codes_and_one_line_messages(capsys, error, code, message):
    @main_wrapper("prog")
    def main(argv=None):
        raise error

    assert main([]) == code
    assert capsys.readouterr().err.strip() == message


def test_a_bug_keeps_its_traceback_and_argparse_codes_pass_through():
    @main_wrapper("prog")
    def buggy(argv=None):
        raise KeyError("bug")

    with pytest.raises(KeyError):
        buggy()

    @main_wrapper("prog")
    def usage(argv=None):
        raise SystemExit(2)

    assert usage() == 2


def test_plain_numbers():
    assert plain(np.float64(-0.005)) == "-0.005"
    assert plain(np.int64(3)) == "3" and plain("fin") == "'fin'"
    assert plain(np.array([1.0, 2.0])) == "[1.0, 2.0]"


def _parser_calls():
    for path in sorted(ROOT.glob("*/**/*.py")):
        if any(part.startswith(".") or part == "tests" for part in path.relative_to(ROOT).parts):
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call):
                name = getattr(node.func, "attr", getattr(node.func, "id", None))
                if name in ("ArgumentParser", "add_parser"):
                    yield path.relative_to(ROOT), node


def test_every_argument_parser_refuses_abbreviations():
    """./Allrun --f started the full mode (argparse's default allow_abbrev=True)."""
    calls = list(_parser_calls())
    assert len(calls) >= 12  # the CLIs, benchmarks and parscale's sub-commands
    missing = [f"{path}:{node.lineno}" for path, node in calls
               if not any(k.arg == "allow_abbrev" and isinstance(k.value, ast.Constant)
                          and k.value.value is False for k in node.keywords)]
    assert not missing, f"argument parsers accepting abbreviations: {', '.join(missing)}"
