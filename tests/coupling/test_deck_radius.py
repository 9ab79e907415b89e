"""pascal/0/radius.json in ParScale's coupling mode: validated as ParScale reads it; the radius
of the intra-particle grid is LIGGGHTS' (ParScale pulls it from LIGGGHTS every coupling step),
and listed radii that differ from LIGGGHTS' are reported by id with both values."""
import json
import shutil
import warnings
from pathlib import Path

import pytest

from coupling import pascal_case as pc
from coupling.deck import run_case
from tests.coupling.coupling_helpers import needs_liggghts

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "liggghts" / "examples" / "poured_bed_gas_cooling"
RADIUS = 3e-3  # the example's spheres


def _case(tmp_path: Path, rows: dict) -> Path:
    case = tmp_path / "case"
    shutil.copytree(EXAMPLE, case)
    (case / "pascal" / "0" / "radius.json").write_text(json.dumps({"name": "radius",
                                                                   "data": rows}))
    return case


def test_radius_json_is_validated_naming_file_and_id(tmp_path):
    case = _case(tmp_path, {"0": [1.0], "1": [RADIUS], "2": [0.002]})
    assert pc.read_pascal(case).radius == {1: RADIUS, 2: 0.002}  # slot 0 ignored, as heat.json
    for rows, match in (({"1": [RADIUS], "5": [-0.003]}, r"0/radius.json:data.5: radius must "
                                                         r"be > 0 m, got -0.003"),
                        ({"1": [RADIUS], "6": [0.001, 2]}, r"0/radius.json:data.6: needs 1 "
                                                           r"values, got 2"),
                        ({"1": ["big"]}, r"0/radius.json:data.1: values must be finite")):
        (case / "pascal" / "0" / "radius.json").write_text(json.dumps({"data": rows}))
        with pytest.raises(pc.CaseError, match=match):
            pc.read_pascal(case)
    (case / "pascal" / "0" / "radius.json").write_text("{not json")
    with pytest.raises(pc.CaseError, match=r"pascal/0/radius.json: is not valid JSON"):
        pc.read_pascal(case)
    settings = pc.read_pascal(_case(tmp_path / "b", {"3": [RADIUS], "4": [0.004]}))
    assert pc.radius_mismatches(settings, [3, 4, 9], [RADIUS, RADIUS, RADIUS]) \
        == [(4, 0.004, RADIUS)]


@needs_liggghts
def test_radius_json_against_liggghts_radius(tmp_path):
    """40 spheres of LIGGGHTS radius 3 mm; 0/radius.json lists all 40, id 7 with 4 mm: one
    warning naming the file, the id and both values; the summary records it; the profiles use
    LIGGGHTS' radius (the same result as without the file)."""
    rows = {str(i): [0.004 if i == 7 else RADIUS] for i in range(1, 41)}
    case = _case(tmp_path, rows)
    variables = {"nParticles": 40, "settleSteps": 200, "coolSteps": 200, "dumpEvery": 100000}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        summary = run_case(case, variables=variables, vtk=False)
    messages = [str(w.message) for w in caught if "radius.json" in str(w.message)]
    assert messages == ["pascal/0/radius.json: 1 of 40 listed atoms have another radius than "
                        "LIGGGHTS' (first: id 7, 0.004 m in the file, 0.003 m in LIGGGHTS); "
                        "LIGGGHTS' radius is used, as ParScale's coupled mode pulls it from "
                        "LIGGGHTS every coupling step"]
    assert summary["radius_json"] == {"checked": 40, "different": 1,
                                      "first": [{"id": 7, "file": 0.004, "liggghts": RADIUS}]}
    plain = tmp_path / "plain"
    shutil.copytree(EXAMPLE, plain)
    reference = run_case(plain, variables=variables, vtk=False)
    assert reference["radius_json"] is None
    assert summary["ledger"]["from_fluid"] == reference["ledger"]["from_fluid"]
