"""pyutils.validation: one wording (field, value printed plainly, allowed range, unit)."""
import math

import numpy as np
import pytest

from pyutils.validation import (ValidationError, choice, in_range, integer, interval,
                                per_particle, plain, positive, real)


def test_plain_numbers_never_show_numpy_reprs():
    assert plain(np.float64(-0.005)) == "-0.005"
    assert plain(np.float32(0.5)) == "0.5"
    assert plain(30.0) == "30" and plain(np.int64(12)) == "12" and plain(-1.0) == "-1"
    assert plain(1e-5) == "1e-05" and plain(2.5e20) == "2.5e+20"
    assert plain(math.nan) == "nan" and plain(-math.inf) == "-inf"
    assert plain("1.0") == "'1.0'" and plain(True) == "True"


def test_interval_marks_open_and_infinite_ends():
    assert interval(0.0, math.inf, low_open=True) == "(0, inf)"
    assert interval(0.0, math.inf) == "[0, inf)"
    assert interval(0.0, 1.0, low_open=True) == "(0, 1]"
    assert interval(1e-4, 0.1) == "[0.0001, 0.1]"
    assert interval() == "(-inf, inf)"


def test_in_range_accepts_the_closed_and_refuses_the_open_ends():
    assert in_range("voidage", 1.0, 0.0, 1.0, low_open=True) == 1.0
    assert type(in_range("voidage", np.float64(0.5), 0.0, 1.0)) is float
    with pytest.raises(ValidationError, match=r"^voidage = 0 is outside the allowed range "
                                              r"\(0, 1\]$"):
        in_range("voidage", 0.0, 0.0, 1.0, low_open=True)
    with pytest.raises(ValidationError, match=r"^e = 1 is outside the allowed range \[0, 1\) -$"):
        in_range("e", 1, 0.0, 1.0, high_open=True, unit="-")


def test_positive_wording_names_field_value_range_and_unit():
    with pytest.raises(ValidationError) as caught:
        positive("conductivity", np.float64(-0.005), unit="W m-1 K-1")
    assert str(caught.value) == ("conductivity = -0.005 is outside the allowed range (0, inf) "
                                 "W m-1 K-1")
    assert caught.value.field == "conductivity" and isinstance(caught.value, ValueError)
    assert "np.float64" not in str(caught.value)
    assert positive("alpha", 0, allow_zero=True) == 0.0
    with pytest.raises(ValidationError, match=r"alpha = -1 is outside the allowed range \[0, inf\)"):
        positive("alpha", -1, allow_zero=True)


@pytest.mark.parametrize("value, words", [
    ("1.0", "conductivity = '1.0' is not a number (a string)"),
    (True, "conductivity = True is not a number (a boolean)"),
    (None, "conductivity = None is not a number (NoneType)"),
    ([1.0], "conductivity = [1.0] is not a number (list)"),
    (1 + 2j, "is not a number (complex)"),
    (math.nan, "conductivity = nan is not finite: the allowed range is (0, inf)"),
    (math.inf, "conductivity = inf is not finite: the allowed range is (0, inf)"),
])
def test_real_refuses_strings_bools_and_non_finite_values(value, words):
    with pytest.raises(ValidationError) as caught:
        positive("conductivity", value)
    assert words in str(caught.value)
    assert real("u", np.array(-2.5)) == -2.5 and real("u", 3) == 3.0
    with pytest.raises(ValidationError, match="u = -inf is not finite"):
        real("u", -math.inf)


def test_integer_refuses_floats_and_bools():
    assert integer("cells", np.int32(4), 3, 10) == 4
    with pytest.raises(ValidationError, match=r"^cells = 4.0 is not an integer: the allowed "
                                              r"range is an integer in \[3, 10\]$"):
        integer("cells", 4.0, 3, 10)
    with pytest.raises(ValidationError, match="cells = True is not an integer"):
        integer("cells", True, 3)
    with pytest.raises(ValidationError, match=r"^cells = 2 is outside the allowed range: an "
                                              r"integer in \[3, inf\)$"):
        integer("cells", 2, 3)


def test_choice_lists_the_allowed_values():
    assert choice("boundary", "fixed", ("adiabatic", "fixed")) == "fixed"
    with pytest.raises(ValidationError, match=r"^boundary = 'open' is not one of the allowed "
                                              r"values 'adiabatic', 'fixed'$"):
        choice("boundary", "open", ("adiabatic", "fixed"))
    with pytest.raises(ValidationError, match="boundary = 3 is not one of"):
        choice("boundary", 3, ("adiabatic", "fixed"))


def test_per_particle_broadcasts_and_names_the_first_bad_element():
    np.testing.assert_array_equal(per_particle("radius", 2e-3, 3), [2e-3] * 3)
    array = np.array([1.0, 2.0])
    assert per_particle("radius", array, 2) is array  # no copy on the hot path
    np.testing.assert_array_equal(per_particle("n", np.array([1, 2]), 2), [1.0, 2.0])
    with pytest.raises(ValidationError, match=r"radius needs one value or 3 values \(one per "
                                              r"particle\), got shape \(2,\)"):
        per_particle("radius", [1.0, 2.0], 3)
    with pytest.raises(ValidationError, match=r"^radius = -0.001 \(particle 1\) is outside the "
                                              r"allowed range \(0, inf\) m$"):
        per_particle("radius", [1e-3, -1e-3, 2e-3], 3, unit="m")
    with pytest.raises(ValidationError, match=r"radius = nan \(particle 2\) is not finite"):
        per_particle("radius", [1e-3, 1e-3, math.nan], 3)
    with pytest.raises(ValidationError, match=r"voidage = 1.5 \(cell 0\) is outside the "
                                              r"allowed range \(0, 1\]"):
        per_particle("voidage", [1.5, 0.5], 2, 0.0, 1.0, item="cell")
    with pytest.raises(ValidationError, match=r"radius = 0 is outside the allowed range"):
        per_particle("radius", 0.0, 3)
    with pytest.raises(ValidationError, match="radius = '1' is not a number"):
        per_particle("radius", "1", 3)
    with pytest.raises(ValidationError, match="radius must be numbers"):
        per_particle("radius", np.array([True, False]), 2)
    with pytest.raises(ValidationError, match="radius must be one number or a list of numbers"):
        per_particle("radius", ["1", "2"], 2)
    np.testing.assert_array_equal(per_particle("q", [-1.0, 1.0], 2, -math.inf), [-1.0, 1.0])


def test_a_message_without_the_field_gets_it_as_prefix():
    assert str(ValidationError("grid.nodes", "is required")) == "grid.nodes: is required"
    assert str(ValidationError("x", "x = 1 is bad")) == "x = 1 is bad"
