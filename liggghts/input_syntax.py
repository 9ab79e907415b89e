"""How a value is written as a word of a LIGGGHTS or LAMMPS input line (no dependencies: the
LAMMPS child's interpreter imports it too).

>>> input_path("/data/my runs/case/in.deck")
'"/data/my runs/case/in.deck"'
>>> input_path("atoms.data")
'atoms.data'
"""
from __future__ import annotations


def input_path(path) -> str:
    """``path`` as a word of a LIGGGHTS or LAMMPS input line: in double quotes when it holds
    white space (a case folder such as ``my runs/case``; both parsers take a quoted word
    whole), as it is otherwise. ValueError for a path with a double quote or a newline, which
    no input line can carry."""
    text = str(path)
    if '"' in text or "\n" in text:
        raise ValueError(f"{text!r}: a path with a double quote or a newline cannot appear in "
                         f"a LIGGGHTS or LAMMPS input line; rename the folder")
    return f'"{text}"' if any(character.isspace() for character in text) else text
