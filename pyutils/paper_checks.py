"""The pass/fail rules of the comparisons with Forgber et al. (2017): pure functions.

Each rule takes our measured numbers and the paper's value (``pyutils.paper_reference.
paper_values``) and says whether they agree; its tolerance is not the paper's but ours, and
lives beside the paper's values in ``pyutils/data/forgber2017.toml`` (``[checks]``), read once
here (:data:`TOLERANCES`). The stages only call these (``stages/paper_bed.py``); each rule is
unit-tested on both sides of its tolerance (``tests/pyutils/test_paper_checks.py``).

>>> slope_agrees(1.9, 0.05, 2.0), slope_agrees(1.46, 0.05, 2.0)
(True, False)
>>> onset_agrees(3e-2, 1e-2), onset_agrees(5e-2, 1e-2)
(True, False)
"""
from __future__ import annotations

import math

from pyutils.paper_reference import paper_values

#: our tolerances ([checks] of forgber2017.toml)
TOLERANCES = paper_values("checks", source=False)


def slope_agrees(slope: float, error: float, paper: float, floor: bool = True) -> bool:
    """Fig. 9: a log-log slope agrees with the paper's if |slope - paper| <= max(k s.e.,
    floor) (``slope_standard_errors``, ``slope_floor``); ``floor=False``: k s.e. alone (the
    sharper alternative a verdict's robustness is told against)."""
    allowed = TOLERANCES["slope_standard_errors"] * error
    return abs(slope - paper) <= (max(allowed, TOLERANCES["slope_floor"]) if floor
                                  else allowed)


def slope_below(slope: float, paper: float, error: float | None = None) -> bool:
    """Fig. 9a's "only at the highest studied shear rate this is not true any more": the top
    decade's slope lies below the paper's; with ``error``, by at least
    ``below_standard_errors`` standard errors (the alternative that can fail on noise)."""
    if error is None:
        return slope < paper
    return slope < paper - TOLERANCES["below_standard_errors"] * error


def near_slope(slope: float, error: float, target: float = 2.0) -> bool:
    """Fig. 9a under a contact law: |slope - target| <= k s.e. (``slope_two_standard_errors``;
    no floor: the test of a law is as sharp as its errors)."""
    return abs(slope - target) <= TOLERANCES["slope_two_standard_errors"] * error


def onset_agrees(onset: float, paper: float) -> bool:
    """Fig. 12: an onset Bi agrees within ``onset_decades`` of the paper's (a finite onset)."""
    return math.isfinite(onset) and abs(math.log10(onset / paper)) <= TOLERANCES["onset_decades"]


def little_influence(ratio: float) -> bool:
    """Fig. 14 at Bi <= 0.1, "little influence" of Pe: q_cond(Pe 100) / q_cond(Pe 0.01) within
    a factor ``little_influence_factor`` of 1."""
    factor = TOLERANCES["little_influence_factor"]
    return 1.0 / factor <= ratio <= factor


def orders_of_magnitude(ratio: float, orders: float = 3.0) -> bool:
    """Fig. 14a at Bi = 25, "changes up to three orders of magnitude": log10(ratio) within
    ``orders_decades`` of ``orders``."""
    return ratio > 0 and abs(math.log10(ratio) - orders) <= TOLERANCES["orders_decades"]


def strong_growth(ratio: float, error: float | None = None) -> bool:
    """Fig. 14 at Bi > 0.1, "strong growth at high Pe": the ratio at least ``strong_growth``;
    with ``error`` (its standard error), still so ``growth_standard_errors`` s.e. below it."""
    spread = 0.0 if error is None else TOLERANCES["growth_standard_errors"] * error
    return ratio - spread >= TOLERANCES["strong_growth"]


def combined_z(value: float, error: float, other: float, other_error: float) -> float:
    """|value - other| / sqrt(error^2 + other_error^2) (inf where both errors are 0)."""
    combined = math.hypot(error, other_error)
    return abs(value - other) / combined if combined > 0 else math.inf


def same_within_errors(value: float, error: float, other: float, other_error: float) -> bool:
    """Two states give "the same" mean (the uniform-start check, the relaxation checks): the
    difference below ``same_standard_errors`` combined standard errors."""
    return combined_z(value, error, other, other_error) < TOLERANCES["same_standard_errors"]


def comparable(ratio: float) -> bool:
    """Fig. 15b's "comparable magnitude": within a factor ``comparable_factor``."""
    factor = TOLERANCES["comparable_factor"]
    return 1.0 / factor <= ratio <= factor


def minimum_agrees(minimum_phi: float, jump: float, paper_phi: float,
                   paper_rise: float) -> bool:
    """Fig. 11: the minimum of q_conv within ``minimum_phi_tolerance`` of the paper's phi, and
    the largest rise above it at least ``rise_fraction`` of the paper's."""
    return abs(minimum_phi - paper_phi) <= TOLERANCES["minimum_phi_tolerance"] \
        and jump >= paper_rise * TOLERANCES["rise_fraction"]


def softer_ratio_agrees(ratio: float, paper: float) -> bool:
    """Fig. 10 at the lower phi, "1.5 times larger": the paper's factor within a factor
    ``softer_factor`` either way, and above ``softer_floor``."""
    factor = TOLERANCES["softer_factor"]
    return max(TOLERANCES["softer_floor"], paper / factor) <= ratio <= paper * factor


def flat(ratio: float) -> bool:
    """Fig. 10 at the higher phi, "little change": within a factor ``flat_factor`` of 1."""
    factor = TOLERANCES["flat_factor"]
    return 1.0 / factor <= ratio <= factor


def collapses(after: float, before: float) -> bool:
    """Fig. 15a's rescaling collapses the points if their log-scatter about one power law
    falls to at most ``collapse_factor`` of the unscaled scatter."""
    return math.isfinite(after) and after <= TOLERANCES["collapse_factor"] * before


def morphology_agrees(ours: float, paper: float) -> bool:
    """Figs. 5 and 6: our fitted g* (Eq. 36) within a factor ``morphology_factor`` of the
    paper's, either way (the paper adjusted g* by eye to its profile: Sect. 3)."""
    factor = TOLERANCES["morphology_factor"]
    return math.isfinite(ours) and ours > 0 and paper / factor <= ours <= paper * factor
