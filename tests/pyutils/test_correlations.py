"""Sphere and bed Nusselt correlations (pyutils.correlations) against hand-computed values."""
import doctest
import math

import pytest

from pyutils import correlations as correlations_module
from pyutils.correlations import (CORRELATIONS, REGISTRY, Nu_packed_bed_Gunn, implied_prandtl,
                                  Nu_sphere_Richter_Nikrityuk,
                                  Nu_sphere_Ranz_Marshall, Nu_sphere_Whitaker,
                                  biot_from_nusselt, correlation, register)


def test_gunn_against_hand_computed_value():
    # Gunn (1978) at Re = 100, Pr = 0.7, voidage 0.4, by hand:
    #   7 - 10(0.4) + 5(0.16)        = 3.8
    #   1.33 - 2.4(0.4) + 1.2(0.16)  = 0.562
    #   Re^0.2 = 10^0.4 = 2.511886,  Re^0.7 = 10^1.4 = 25.118864,  Pr^(1/3) = 0.887904
    #   3.8 (1 + 0.7 * 2.511886 * 0.887904) = 3.8 * 2.561220 = 9.732635
    #   0.562 * 25.118864 * 0.887904          = 0.562 * 22.303140 = 12.534365
    #   Nu = 9.732635 + 12.534365 = 22.267000
    assert Nu_packed_bed_Gunn(100.0, 0.7, 0.4) == pytest.approx(22.267000, abs=2e-6)


def test_gunn_limits():
    # a lone sphere in still fluid: Nu = 7 - 10 + 5 = 2
    assert Nu_packed_bed_Gunn(0.0, 0.7, 1.0) == pytest.approx(2.0, abs=1e-14)
    # voidage 1, Re = 10, Pr = 0.7: 2 (1 + 0.7 * 10^0.2 * 0.887904) + 0.13 * 10^0.7 * 0.887904
    #   = 2 (1 + 0.7 * 1.584893 * 0.887904) + 0.13 * 5.011872 * 0.887904 = 3.970126 + 0.578508
    assert Nu_packed_bed_Gunn(10.0, 0.7, 1.0) == pytest.approx(4.548634, abs=2e-6)
    # heat transfer rises as the bed gets denser at fixed Re (more interstitial velocity)
    values = [Nu_packed_bed_Gunn(50.0, 0.7, voidage) for voidage in (1.0, 0.8, 0.6, 0.4)]
    assert values == sorted(values)


def test_single_sphere_correlations():
    # Ranz-Marshall, Re = 100, Pr = 0.7: 2 + 0.6 * 10 * 0.887904 = 7.327424
    assert Nu_sphere_Ranz_Marshall(100.0, 0.7) == pytest.approx(7.327424, abs=2e-6)
    # Whitaker, Re = 100, Pr = 1: 2 + 0.4 * 10 + 0.06 * 100^(2/3) = 6 + 0.06 * 21.544347 = 7.292661
    assert Nu_sphere_Whitaker(100.0, 1.0) == pytest.approx(7.292661, abs=2e-6)
    # viscosity correction (mu/mu_s)^0.25 multiplies the convective part only: ratio 2
    corrected = Nu_sphere_Whitaker(100.0, 1.0, mu=2.0e-5, muw=1.0e-5)
    assert corrected == pytest.approx(2.0 + 5.292661 * 2**0.25, abs=2e-6)
    # Richter-Nikrityuk, Re = 100, Pr = 0.7: 1.76 + 0.55 * 0.887904 * 10
    # + 0.014 * 0.887904 * 21.544347 = 1.76 + 4.883472 + 0.267811 = 6.911283
    assert Nu_sphere_Richter_Nikrityuk(100.0, 0.7) == pytest.approx(6.911283, abs=2e-6)
    # the others tend to the conduction limit 2 as Re -> 0 (Gunn slowest, through Re^0.2);
    # Richter-Nikrityuk's DNS fit to 1.76 (it is fitted from Re = 10 on)
    for name, correlation in CORRELATIONS.items():
        limit = 1.76 if name.startswith("Richter") else 2.0
        assert correlation(1e-30, 0.7) == pytest.approx(limit, abs=1e-5), name


def test_implied_prandtl_inverts_the_correlation():
    # the Pr that gives a correlation's own Nu back, and none where no Pr can
    for name in REGISTRY:
        nusselt = correlation(name).single_sphere(10.0, 2.0)
        assert implied_prandtl(name, 10.0, nusselt) == pytest.approx(2.0, rel=1e-9), name
    assert math.isnan(implied_prandtl("ranz_marshall", 10.0, 1.5))  # below Nu(Pr -> 0) = 2


def test_biot_from_nusselt_is_eq_21():
    # Bi = alpha d_p / lambda_p = Nu lambda_f / lambda_p
    assert biot_from_nusselt(3.5, 7.0) == pytest.approx(0.5, rel=1e-14)


@pytest.mark.parametrize("call, message", [
    (lambda: Nu_packed_bed_Gunn(-1.0, 0.7, 0.4), r"Re = -1 is outside the allowed range \[0, inf\)"),
    (lambda: Nu_packed_bed_Gunn(10.0, 0.0, 0.4), r"Pr = 0 is outside the allowed range \(0, inf\)"),
    (lambda: Nu_packed_bed_Gunn(10.0, 0.7, 1.2), r"voidage = 1.2 is outside the allowed range \(0, 1\]"),
    (lambda: Nu_packed_bed_Gunn(10.0, 0.7, 0.2), r"voidage = 0.2 is outside .* \[0.35, 1\]"),
    (lambda: Nu_packed_bed_Gunn(2e5, 0.7, 0.5), r"Re = 200000 is outside .* \[0, 100000\]"),
    (lambda: Nu_sphere_Ranz_Marshall(500.0, 0.7), r"Re = 500 is outside .* \[0, 200\]"),
    (lambda: Nu_sphere_Ranz_Marshall(float("nan"), 0.7), r"Re = nan is not finite: the allowed range is \[0, inf\)"),
    (lambda: Nu_sphere_Whitaker(1.0, 0.7), r"Re = 1 is outside .* \[3.5, 76000\]"),
    (lambda: Nu_sphere_Whitaker(10.0, 0.71, mu=1.0), r"mu and muw must be given together"),
    (lambda: Nu_sphere_Whitaker(10.0, 0.71, mu=1.0, muw=0.1), r"mu/muw = 10 is outside"),
    (lambda: Nu_sphere_Whitaker("ten", 0.71), r"Re = 'ten' is not a number \(a string\)"),
    (lambda: biot_from_nusselt(3.0, 0.0), r"conductivity_ratio = 0 is outside the allowed range \(0, inf\)"),
])
def test_invalid_input_names_the_argument_and_range(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_extrapolation_is_explicit():
    # outside the fitted range only with extrapolate=True; then the formula itself
    value = Nu_sphere_Whitaker(1.0, 0.7, extrapolate=True)
    assert value == pytest.approx(2.0 + 0.46 * 0.7**0.4, rel=1e-12)
    assert math.isfinite(Nu_packed_bed_Gunn(10.0, 0.7, 0.3, extrapolate=True))


def test_correlations_take_one_value_per_particle():
    import numpy as np

    from pyutils.correlations import Nu_packed_bed_Gunn, Nu_sphere_Ranz_Marshall

    reynolds = np.array([0.0, 1.0, 10.0, 100.0])
    voidage = np.array([1.0, 0.8, 0.5, 0.4])
    expected = [Nu_packed_bed_Gunn(float(r), 0.7, float(e)) for r, e in zip(reynolds, voidage)]
    np.testing.assert_allclose(Nu_packed_bed_Gunn(reynolds, 0.7, voidage), expected, rtol=1e-15)
    np.testing.assert_allclose(Nu_sphere_Ranz_Marshall(reynolds, 0.7),
                               2 + 0.6 * np.sqrt(reynolds) * 0.7 ** (1 / 3), rtol=1e-15)
    import pytest

    with pytest.raises(ValueError, match="voidage"):
        Nu_packed_bed_Gunn(reynolds, 0.7, np.array([1.0, 0.8, 1.2, 0.5]))


# ---------------------------------------------------------------------------- the registry
REGISTERED = sorted(REGISTRY)


def test_the_registry_holds_every_correlation_once():
    assert REGISTERED == ["gunn", "ranz_marshall", "richter_nikrityuk", "whitaker"]
    assert correlation("gunn").function is Nu_packed_bed_Gunn
    assert correlation("ranz_marshall").function is Nu_sphere_Ranz_Marshall
    assert correlation("whitaker").function is Nu_sphere_Whitaker
    # the sphere CHT comparison's labels (keys of its result JSON) come from the registry
    assert correlation("richter_nikrityuk").function is Nu_sphere_Richter_Nikrityuk
    assert list(CORRELATIONS) == ["Gunn (1978), voidage 1", "Ranz-Marshall (1952)",
                                  "Whitaker (1972)", "Richter-Nikrityuk (2012)"]
    with pytest.raises(ValueError, match="correlation = 'wakao' is not one of the allowed "
                                         "values 'gunn', 'ranz_marshall', 'whitaker', "
                                         "'richter_nikrityuk'"):
        correlation("wakao")
    with pytest.raises(ValueError, match="already registered"):
        register("gunn", author="x", year=1, reference="x",
                 ranges={"Re": (0, 1), "Pr": (0, 1)})(lambda Re, Pr, extrapolate=False: 2.0)


@pytest.mark.parametrize("name", REGISTERED)
def test_every_correlation_has_a_reference_a_running_example_and_ranges(name):
    entry = correlation(name)
    assert entry.reference in " ".join(entry.function.__doc__.split())  # cited where defined
    assert str(entry.year) in entry.reference and entry.author.split("-")[0] in entry.reference
    finder = doctest.DocTestFinder()
    examples = [test for test in finder.find(entry.function, name) if test.examples]
    assert examples, f"{name}: no >>> example in its docstring"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in examples:
        test.globs = vars(correlations_module).copy()
        runner.run(test)
    assert runner.failures == 0
    assert set(entry.ranges) == {"Re", "Pr"} | ({"voidage"} if entry.voidage else set())
    # the function accepts its whole fitted range and refuses just outside it (unless
    # extrapolating): the registered ranges are the ones the function enforces
    base = {argument: low if high == math.inf else 0.5 * (low + high)
            for argument, (low, high) in entry.ranges.items()}
    base["Pr"] = max(base["Pr"], 0.7)

    def call(extrapolate=False, **changed):
        values = {**base, **changed}
        return entry.nusselt(values["Re"], values["Pr"], values.get("voidage", 1.0),
                             extrapolate=extrapolate)

    assert math.isfinite(call())
    for argument, (low, high) in entry.ranges.items():
        for edge in (low, high):
            if math.isfinite(edge) and (edge > 0 or argument != "Pr"):
                assert math.isfinite(call(**{argument: edge})), (argument, edge)
        for outside in (low * 0.9 if low > 0 else None, high * 1.1 if high < 1.0 else
                        high * 1.1 if math.isfinite(high) else None):
            if outside is None or (argument == "voidage" and outside > 1.0):
                continue
            with pytest.raises(ValueError, match=f"{argument} = .* is outside the "
                                                 f"correlation's range"):
                call(**{argument: outside})
            assert math.isfinite(call(extrapolate=True, **{argument: outside}))
