"""The paper's figures on the paper's bed: the slope and onset arithmetic, and the shipped
reference runs still belong to their grids (a change of a case or option field would silently
orphan them: quick mode would then report nothing)."""
import json
import math

import pytest

from coupling.sweep import GRIDS, load_grid
from stages import paper_bed


def _row(gamma_dot, conductive, error=0.0, biot=1e-4):
    return {"gamma_dot": gamma_dot, "conductive": conductive, "conductive_error": error,
            "biot": biot}


def test_decade_slope_and_its_error():
    slope, error = paper_bed.decade_slope(_row(1e-3, 1e-5, 1e-7), _row(1e-2, 1e-3, 1e-5))
    assert slope == pytest.approx(2.0, rel=1e-12)
    # two 1 % errors, independent: sqrt(2) % in the ratio, / ln 10 per decade
    assert error == pytest.approx(math.sqrt(2) * 0.01 / math.log(10), rel=1e-12)
    slope, _ = paper_bed.decade_slope(_row(1e-4, 0.3), _row(1e-1, 0.3))
    assert slope == 0.0


def test_onset_biot_interpolates_in_log_biot():
    rows = [_row(0.01, q, biot=b) for b, q in ((1e-4, 1.0), (1e-3, 1.0), (1e-2, 0.81),
                                                (1e-1, 0.1))]
    # 0.9 of the plateau lies halfway (in log q) between 1.0 at 1e-3 and 0.81 at 1e-2
    assert paper_bed.onset_biot(rows) == pytest.approx(10 ** -2.5, rel=1e-9)
    assert math.isnan(paper_bed.onset_biot(rows[:2]))


@pytest.mark.parametrize("name", paper_bed.paper_grids())
def test_reference_runs_belong_to_their_grid(name):
    _, points = load_grid(GRIDS / f"{name}.toml")
    by_key = {point.key: point for point in points}
    folder = paper_bed.REFERENCE_RUNS / name / "points"
    stored = sorted(folder.glob("*.json")) if folder.is_dir() else []
    for path in stored:
        data = json.loads(path.read_text())
        assert path.stem in by_key, f"{path} matches no point of {name}.toml"
        assert data["parameters"] == json.loads(json.dumps(by_key[path.stem].parameters()))
        result = data["result"]
        assert result["contact_rule"] == "both_in_region"
        assert "structure" in result and isinstance(result["ordered"], bool)
        assert abs(result["energy_ledger"]["relative_residual"]) < 1e-9
    # a checkpoint shipped part-way belongs to an unfinished point (or trajectory of points:
    # coupling.sweep's mechanics key) of the grid
    members = paper_bed._members(points)
    for path in sorted((paper_bed.REFERENCE_RUNS / name / "in_progress").glob("*.npz")):
        assert path.stem in members, path
        assert any(not (folder / f"{key}.json").exists() for key in members[path.stem]), path


def test_figure15_recognises_a_collapse_and_its_absence(tmp_path):
    """Fluxes built to lie on one curve after the paper's rescaling collapse (scatter ~0);
    fluxes whose phi dependence is another (exponential in phi) do not."""
    phi_c, a, b = (paper_bed.CRITICAL_VOLUME_FRACTION, paper_bed.EXPONENT_A,
                   paper_bed.EXPONENT_B)

    def rows(collapsing):
        out = []
        for phi in (0.50, 0.55, 0.58, 0.60):
            for gamma_dot in (1e-3, 1e-2, 1e-1):
                x = gamma_dot / abs(phi - phi_c) ** b
                q = (1e-2 * x ** 0.8 * abs(phi - phi_c) ** a if collapsing
                     else 1e-2 * gamma_dot ** 0.8 * 10 ** (20 * (phi - 0.5)))
                out.append({"phi": phi, "gamma_dot": gamma_dot, "peclet": 0.01, "biot": 1e-4,
                            "lateral": 6, "conductive": q, "ordered": False})
        return out

    _, data = paper_bed.figure15(rows(True), tmp_path)
    below = data["phi < phi_c"]
    assert below["scatter_after"] < 1e-9 < below["scatter_before"]
    assert below["best_a"] == pytest.approx(a, abs=2e-3)  # the exponent that was built in
    assert below["scatter_best_a"] < 1e-4 * below["scatter_before"]
    _, data = paper_bed.figure15(rows(False), tmp_path)
    assert data["phi < phi_c"]["scatter_after"] > 0.5 * data["phi < phi_c"]["scatter_before"]


def _point(phi, gamma_dot, peclet, biot, conductive, error=0.0, **extra):
    return {"phi": phi, "gamma_dot": gamma_dot, "peclet": peclet, "biot": biot, "lateral": 6,
            "layer": 1.0, "conductive": conductive, "conductive_error": error,
            "convective": 0.0, "convective_error": 0.0, "diffusivity": math.nan,
            "diffusivity_error": math.nan, "ordered": False, **extra}


def test_figure13_groups_by_fixed_pi_and_judges_the_fall_with_pe(tmp_path):
    """At fixed Pi^-1 = Bi/Pe the paper's panel a says q_cond falls as Pe grows; a fall within
    twice the combined error is not one, an ordered bed is never used."""
    rows = [_point(0.58, 0.01, 0.01, 1e-3, 0.10, 0.002), _point(0.58, 0.01, 1.0, 0.1, 0.07, 0.002),
            _point(0.58, 0.01, 100.0, 10.0, 0.02, 0.002),
            _point(0.58, 0.01, 0.01, 1e-5, 0.10, 0.01), _point(0.58, 0.01, 100.0, 0.1, 0.09, 0.01),
            _point(0.58, 0.01, 1.0, 1e-3, 0.001, 0.0, ordered=True)]
    _, data = paper_bed.figure13(rows, tmp_path)
    assert data["0.58/0.1"]["falls"] is True and data["0.58/0.1"]["ratio"] == pytest.approx(0.2)
    assert data["0.58/0.001"]["falls"] is False  # 0.10 -> 0.09 with errors of 0.01
    assert set(data["0.58/0.001"]["by_peclet"]) == {0.01, 100.0}  # the ordered point left out
    assert (tmp_path / "fig13_paper_bed.png").is_file()


def test_figure10_11_compares_q_conv_with_the_diffusion_estimate(tmp_path):
    """4 phi D* Pe beside the measured q_conv; the minimum over phi and the jump above it."""
    rows = []
    for phi, d_star, factor in ((0.50, 0.05, 1.0), (0.54, 0.045, 1.0), (0.58, 0.04, 1.0),
                                (0.62, 0.2, 1.0)):
        for peclet in (1.0, 100.0):
            estimate = 4 * phi * d_star * peclet
            rows.append(_point(phi, 0.1, peclet, 1e-4, 0.1, convective=factor * estimate,
                               convective_error=0.1 * estimate, diffusivity=d_star,
                               diffusivity_error=0.001))
    _, data = paper_bed.figure10_11(rows, tmp_path)
    assert data["measured_over_estimate"]["median"] == pytest.approx(1.0)
    assert data["fig11a"]["minimum_phi"] == 0.58
    assert data["fig11a"]["jump_above_minimum"] == pytest.approx(0.62 * 0.2 / (0.58 * 0.04))


def test_layer_thickness_pairs_the_same_point(tmp_path):
    rows = [_point(0.6, 0.1, 0.01, 1e-4, 0.10, 0.001),
            _point(0.6, 0.1, 0.01, 1e-4, 0.12, 0.001, layer=2.0),
            _point(0.6, 0.01, 0.01, 25.0, 0.01, 0.001, layer=2.0)]  # no 1 d_p partner
    lines, data = paper_bed.layer_thickness(rows)
    assert list(data) == ["0.6/0.1/0.01/0.0001/6"]
    assert data["0.6/0.1/0.01/0.0001/6"]["ratio"] == pytest.approx(1.2)
    assert paper_bed.layer_thickness(rows[2:]) == ([], {})


def test_figure12_onsets_per_panel_and_an_unresolved_bracket(tmp_path):
    """Panels a (Pe 0.01), c (Pe 100) and e (Pe 1: no value in the paper, judged against a and
    c) at gamma_dot 1e-2: an onset between Bi values a decade apart is interpolated; one
    bracketed by two Bi more than a decade apart is reported as unresolved, not as a number."""
    rows = [_point(0.60, 0.01, 0.01, b, q) for b, q in ((1e-4, 1.0), (1e-3, 1.0), (1e-2, 0.81),
                                                        (1e-1, 0.1))]
    rows += [_point(0.60, 0.01, 1.0, b, q) for b, q in ((1e-4, 1.0), (1e-2, 1.0), (1.0, 0.2))]
    rows += [_point(0.64, 0.01, 1.0, b, q) for b, q in ((1e-4, 1.0), (1e-2, 1.0), (0.1, 0.81),
                                                        (1.0, 0.3))]
    for peclet, fall_at in ((0.01, 1e-3), (100.0, 1.0)):  # onsets 10^-2.5 and 10^0.5 at 0.64
        rows += [_point(0.64, 0.01, peclet, b, q) for b, q in (
            (1e-4, 1.0), (fall_at, 1.0), (10 * fall_at, 0.81), (100 * fall_at, 0.3))]
    lines, data = paper_bed.figure12(rows, tmp_path)
    assert data["0.6/0.01"]["onset_biot"] == pytest.approx(10 ** -2.5, rel=1e-9)
    assert math.isnan(data["0.6/1"]["onset_biot"])  # between 1e-2 and 1: two decades apart
    assert data["0.64/1"]["onset_biot"] == pytest.approx(10 ** -1.5, rel=1e-9)
    panel_e = [line for line in lines if line.startswith("| e |")]
    assert len(panel_e) == 2 and all("| not stated |" in line for line in panel_e)
    assert "onset between Bi 0.01 and 1, unresolved" in panel_e[0]
    assert data["0.64/100"]["onset_biot"] == pytest.approx(10 ** 0.5, rel=1e-9)
    assert "between a and c (as the paper's trend)" in panel_e[1]
    assert (tmp_path / "fig12_paper_bed.png").is_file()


def test_figure14_reports_the_papers_own_gamma_dot_and_each_curves_boxes(tmp_path):
    """Panel a at the paper's gamma_dot = 1e-4 beside a* at 1e-3; the ratio Pe 100 / 0.01 per
    Bi, judged against the paper's statement; a curve whose points come from two boxes says so;
    Fig. 12's b (the same points, two Bi) gives the fall but no onset."""
    rows = [_point(0.60, 1e-4, 0.01, 1e-4, 0.010, lateral=8),
            _point(0.60, 1e-4, 100.0, 1e-4, 0.012, lateral=8),
            _point(0.60, 1e-4, 0.01, 25.0, 1e-5, lateral=8),
            _point(0.60, 1e-4, 100.0, 25.0, 4e-3, lateral=6),  # 400x: within 10^(3 +- 0.5)
            _point(0.60, 1e-3, 0.01, 25.0, 2e-5, lateral=6),
            _point(0.60, 1e-3, 100.0, 25.0, 4e-5, lateral=6)]
    lines, data = paper_bed.figure14(rows, tmp_path)
    assert data["0.6/0.0001/0.0001"]["ratio"] == pytest.approx(1.2)
    assert data["0.6/0.0001/25"]["ratio"] == pytest.approx(400.0)
    assert data["0.6/0.001/25"]["ratio"] == pytest.approx(2.0)
    panel_a = [line for line in lines if line.startswith("| a |")]
    assert len(panel_a) == 2 and "| 8 |" in panel_a[0] and "| 6, 8 |" in panel_a[1]
    assert all(line.endswith("| agrees | robust |") for line in panel_a)
    assert "| up to three orders of magnitude |" in panel_a[1]
    rows[3]["conductive"] = 3e-3  # 300x: the growth, but under 10^2.5
    lines, _ = paper_bed.figure14(rows, tmp_path)
    line = [line for line in lines if line.startswith("| a |")][1]
    assert line.endswith("(measured: 2.5 decades, fewer) | differs | robust |")
    rows[2].update(conductive_error=1e-6)  # 10 % and 0 %: the ratio's error is 10 %
    _, data = paper_bed.figure14(rows, tmp_path)
    assert data["0.6/0.0001/25"]["ratio_error"] == pytest.approx(30.0)
    assert [line for line in lines
            if line.startswith("| a* |")][0].endswith("| differs | robust |")
    assert (tmp_path / "fig14_paper_bed.png").is_file()
    lines, data = paper_bed.figure12(rows, tmp_path)
    assert data["0.6/0.01/0.0001"]["fall"] == pytest.approx(1e-3)
    assert data["0.6/100/0.0001"]["fall"] == pytest.approx(0.25)
    panel_b = [line for line in lines if line.startswith("| b |")]
    assert len(panel_b) == 1 and panel_b[0].endswith("| too few Bi for an onset | - |")


def test_figure12_pe1_onset_is_judged_at_its_own_gamma_dot(tmp_path):
    """Panel f* (Pe 1, gamma_dot 1e-3) lies between b* and d* at 1e-3; the a, c onsets at 1e-2
    (both below it here) must not be the ones it is judged against."""
    def curve(gamma, peclet, fall_at):  # onset at 10^(log10(fall_at) + 0.5)
        return [_point(0.60, gamma, peclet, b, q) for b, q in (
            (1e-4, 1.0), (fall_at, 1.0), (10 * fall_at, 0.81), (100 * fall_at, 0.3))]
    rows = (curve(0.01, 0.01, 1e-4) + curve(0.01, 100.0, 1e-3)
            + curve(1e-3, 0.01, 1e-3) + curve(1e-3, 100.0, 0.1) + curve(1e-3, 1.0, 1e-2))
    lines, data = paper_bed.figure12(rows, tmp_path)
    assert data["0.6/1/0.001"]["onset_biot"] == pytest.approx(10 ** -1.5, rel=1e-9)
    panel = [line for line in lines if line.startswith("| f* |")]
    assert len(panel) == 1 and "between b* and d* (as the paper's trend)" in panel[0]


def test_the_area_law_section_finds_which_law_gives_slope_two(tmp_path):
    """Rows built with slope 1.5 under Eq. 10 and 2 under G ~ A_co (1 % errors): the section
    says the area law gives the paper's slope and Eq. 10 does not; a drifting point is left
    out."""
    rows = []
    for law, slope in (("sqrt_area", 1.5), ("area", 2.0)):
        for gamma in (1e-1, 1e-2, 1e-3, 1e-4):
            q = 0.1 * (gamma / 0.1) ** slope
            rows.append({"law": law, "biot": 1e-4, "gamma_dot": gamma, "conductive": q,
                         "conductive_error": 0.01 * q, "ordered": False, "drifting": False})
    rows.append(dict(rows[0], gamma_dot=3e-2, conductive=1.0, drifting=True))
    lines, data = paper_bed.area_law(rows, tmp_path)
    assert data["slope_two"] == {"sqrt_area/0.0001": False, "area/0.0001": True}
    assert data["slopes"]["area/0.0001/0.001 -> 0.01"]["slope"] == pytest.approx(2.0)
    assert any("Slope two in both slow decades: area/0.0001" in line for line in lines)
    assert (tmp_path / "fig9a_area_law.png").is_file()
    assert paper_bed.area_law([], tmp_path)[1] == {}


def test_a_verdict_says_which_open_choice_flips_it():
    """Fig. 12's onset verdict under every onset fraction, contact rule and window: a curve
    whose fall is steep agrees under all of them (robust); one that falls slowly through the
    paper's half decade flips with the fraction, and one whose second half differs flips with
    the window (fragile, naming the choice)."""
    def curve(values, later=None):
        rows = []
        for index, (biot, q) in enumerate(values):
            series = [q] * 8 + [later[index] if later else q] * 8
            rows.append({"biot": biot, "conductive": q, "conductive_midpoint": q,
                         "series": series, "series_midpoint": series, "steady_start": 0})
        return rows

    def judged(rows, fraction, paper=1e-2):
        onset = paper_bed.onset_biot(rows, fraction)
        return math.isfinite(onset) and abs(math.log10(onset / paper)) <= 0.5

    steep = curve([(1e-4, 1.0), (1e-3, 1.0), (5e-3, 1.0), (2e-2, 1e-4), (1e-1, 1e-5)])
    assert paper_bed.robustness(judged, steep) == "robust"  # onsets 5.1e-3 ... 5.5e-3
    # 10 %: 4.4e-3 (agrees); 30 %: 0.036, 50 %: later (more than half a decade off)
    slow = curve([(1e-4, 1.0), (1e-3, 1.0), (1e-2, 0.85), (1e-1, 0.6), (1.0, 0.45)])
    assert paper_bed.robustness(judged, slow).startswith("fragile: 30 %, 50 %")
    # the steep fall in the window's first half only: its second half shows none
    late = curve([(1e-4, 1.0), (1e-3, 1.0), (5e-3, 1.0), (2e-2, 1e-4), (1e-1, 1e-5)],
                 later=[1.0] * 5)
    verdict = paper_bed.robustness(judged, late)
    assert verdict.startswith("fragile") and "second half" in verdict.split(" (")[0]


def test_the_uniform_start_check_pairs_twins_and_can_fail():
    """Issue 21 item 4: a uniform-start state against its twin of the same (phi, Pe, Bi) and
    trajectory; the criterion (fixed in the grids before their runs) is < 2 combined s.e."""
    from types import SimpleNamespace

    def row(q, error, start, biot=1e-3, phi=0.6):
        return {"phi": phi, "peclet": 1.0, "biot": biot, "gamma_dot": 1e-4, "lateral": 8,
                "law": "sqrt_area", "conductive": q, "conductive_error": error,
                "case": SimpleNamespace(initial_profile=start), "drifting": False}

    twins = [row(6.8e-4, 4e-5, "linear"), row(4.4e-5, 1e-5, "fin", biot=5.0)]
    uniform = [row(5.2e-4, 4e-5, "uniform"), row(4.5e-5, 1e-5, "uniform", biot=5.0),
               row(1e-3, 1e-5, "uniform", phi=0.64)]  # no twin: left out
    lines, data = paper_bed.uniform_start(uniform, twins)
    assert set(data) == {"0.6/1/0.001", "0.6/1/5"}
    assert data["0.6/1/0.001"]["same"] is False  # 2.8 s.e. apart
    assert data["0.6/1/0.001"]["z"] == pytest.approx(1.6e-4 / math.hypot(4e-5, 4e-5))
    assert data["0.6/1/5"]["same"] is True
    assert sum("**no**" in line for line in lines) == 1


def test_the_longer_relaxation_check_judges_both_criteria_and_names_the_structure():
    """fig12bdf_long_relax's criteria (fixed in its grid): uniform vs linear start here, and
    the linear start here vs fig12bdf_stiff_paper's, each < 2 combined s.e.; the region-B
    coordination of the two windows beside the q_cond ratio."""
    from types import SimpleNamespace

    def row(q, error, start, peclet, z=0.7):
        return {"phi": 0.6, "peclet": peclet, "biot": 1e-3, "gamma_dot": 1e-4, "lateral": 8,
                "law": "sqrt_area", "conductive": q, "conductive_error": error,
                "case": SimpleNamespace(initial_profile=start), "drifting": False,
                "coordination": z, "overlap": 1.2e-5}

    longer = [row(9e-4, 1e-4, "linear", 1.0), row(8.5e-4, 1e-4, "uniform", 1.0),
              row(9e-4, 1e-4, "linear", 100.0), row(5e-4, 1e-4, "uniform", 100.0)]
    short = [row(7.2e-4, 4e-5, "linear", 1.0, z=0.5), row(3e-4, 4e-5, "linear", 100.0, z=0.5)]
    lines, data = paper_bed.long_relaxation(longer, short)
    assert data["1/0.001"]["relaxed"] and not data["100/0.001"]["relaxed"]  # 0.35, 2.8 s.e.
    assert data["1/0.001"]["steady"] and not data["100/0.001"]["steady"]  # 1.67, 5.6 s.e.
    assert any("Relaxed: 1 of 2 states" in line and "steady: 1 of 2" in line for line in lines)
    assert data["structure"]["coordination"] / data["structure"]["coordination_short"] \
        == pytest.approx(1.4)
    assert any("coordination there is 0.70 against 0.50 (1.40x)" in line for line in lines)
    assert paper_bed.long_relaxation([], short) == ([], {})


def test_the_paper_panels_draw_a_curve_per_the_papers_variable_and_say_when_empty(tmp_path):
    """Fig. 9 and Fig. 13 as the paper draws them: one curve per Bi (per Pe) in each panel, a
    flagged point still drawn (hollow), a panel without points left without curves (it says so
    in words); Figs. 10 and 11 go to files of their own."""
    from stages import paper_panels
    rows = [_point(0.58, g, 0.01, biot, 1e-3 * g, 1e-5) for g in (1e-3, 1e-2, 1e-1)
            for biot in (1e-4, 10.0)] + [_point(0.58, 1e-4, 0.01, 1e-4, 1e-7, ordered=True)]
    curves = paper_panels.figure9(rows, paper_bed.usable, 2.0, tmp_path / "fig9.png")
    assert curves == {"a": 2, "b": 0}
    rows = [_point(0.64, 0.01, pe, biot, 0.1) for pe in (0.01, 1.0, 100.0)
            for biot in (1e-3, 1e-1)]
    assert paper_panels.figure13(rows, paper_bed.usable, tmp_path / "fig13.png") == \
        {"a": 0, "b": 3}
    assert (tmp_path / "fig9.png").stat().st_size > 20_000
    paper_bed.figure10_11([_point(0.54, g, pe, 1e-4, 0.1, convective=0.1 * pe,
                                  convective_error=0.01)
                           for g in (0.1, 0.01) for pe in (1.0, 100.0)], tmp_path)
    assert (tmp_path / "fig10_paper_bed.png").is_file()
    assert (tmp_path / "fig11_paper_bed.png").is_file()
