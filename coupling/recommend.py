"""Which particle model does a *bed* need: lumped (uniform temperature) or 1-D radial?

:func:`parscale.recommend.recommend` answers for one particle cooled by a fluid (Biot number
only). In a sheared bed two more things decide (Forgber et al. 2017, Sect. 3.2 and 4.3-4.5):
contact conduction heats a particle through its surface on the contact time scale, and the
Peclet number (Eq. 20) sets how far that heat gets into the particle before it moves on; the
paper finds the uniform-temperature model adequate below Bi ~ 1e-3 and the conductive flux
falling with Bi beyond Bi ~ 1e-2 (Pe = 0.01) or ~ 1 (Pe = 100) (Fig. 12), with intra-particle
gradients largest at high Pe and Bi (Fig. 8).

:func:`recommend_bed` decides from *measured* bed differences: the same bed (same DEM
trajectory) run with lumped and with 1-D particles, the relative difference of the heat
through region A and of the conductive flux (Eq. 10), interpolated in (log Pe, log Bi)
between the measured points (``coupling/lumped_vs_1d_reference.json``, produced by
``./Allrun coupled_bed``; pass ``measurements`` to use another table). Outside the measured
range it falls back to the paper's statement (lumped below Bi = 1e-3) and to the
single-particle recommendation. The 1-D node count comes from the single-particle
recommendation at the same tolerance (at least 5 nodes).
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from parscale.recommend import recommend
from pyutils.validation import in_range

REFERENCE = Path(__file__).resolve().parent / "lumped_vs_1d_reference.json"
#: the paper's bound for the uniform-temperature model in its beds (abstract, Sect. 5)
PAPER_LUMPED_BIOT = 1e-3


@dataclasses.dataclass(frozen=True)
class BedRecommendation:
    model: str  # "lumped" or "1-D"
    nodes: int  # 1 for lumped
    estimated_flux_error: float  # of the lumped model, relative (nan if not measured)
    basis: str  # "measured", "paper bound", "single particle"
    single_particle_lumped_error: float

    def describe(self) -> str:
        if self.model == "lumped":
            head = "lumped particles"
        else:
            head = f"1-D radial particles, {self.nodes} nodes (compact4)"
        error = ("" if math.isnan(self.estimated_flux_error) else
                 f"; lumped flux error in the bed {self.estimated_flux_error:.2g}")
        return (f"{head} (basis: {self.basis}{error}; single-particle lumped error "
                f"{self.single_particle_lumped_error:.2g})")


def _load(measurements):
    if measurements is None:
        if not REFERENCE.exists():
            return []
        measurements = REFERENCE
    if isinstance(measurements, (str, Path)):
        data = json.loads(Path(measurements).read_text())
        measurements = data["rows"] if isinstance(data, dict) else data
    return [row for row in measurements
            if row["biot"] > 0 and row["peclet"] > 0]


def measured_lumped_error(peclet: float, biot: float, measurements=None) -> float:
    """Relative flux error of lumped particles at (Pe, Bi), interpolated linearly in
    (log Pe, log Bi) from the measured rows (max of heat-through-A and conductive-flux
    differences); nan outside the measured range."""
    rows = _load(measurements)
    if not rows:
        return math.nan
    pes = sorted({row["peclet"] for row in rows})
    bis = sorted({row["biot"] for row in rows})
    if not (pes[0] <= peclet <= pes[-1] and bis[0] <= biot <= bis[-1]):
        return math.nan
    table = {(row["peclet"], row["biot"]): max(abs(row["power_top_difference"]),
                                               abs(row["conductive_difference"]))
             for row in rows}

    def bracket(values, x):
        index = int(np.clip(np.searchsorted(values, x), 1, len(values) - 1)) \
            if len(values) > 1 else 0
        low, high = values[max(index - 1, 0)], values[index]
        weight = 0.0 if high == low else (math.log(x) - math.log(low)) / (
            math.log(high) - math.log(low))
        return low, high, weight

    p0, p1, wp = bracket(pes, peclet)
    b0, b1, wb = bracket(bis, biot)
    corners = [(p0, b0, (1 - wp) * (1 - wb)), (p1, b0, wp * (1 - wb)),
               (p0, b1, (1 - wp) * wb), (p1, b1, wp * wb)]
    if any((p, b) not in table for p, b, w in corners if w > 0):
        return math.nan
    return float(sum(w * table[(p, b)] for p, b, w in corners if w > 0))


def recommend_bed(peclet: float, biot: float, tolerance: float = 0.05, *,
                  measurements=None) -> BedRecommendation:
    """The particle model a sheared bed at (Pe, Bi) needs for fluxes within ``tolerance``.

    >>> recommend_bed(1.0, 1e-4).model
    'lumped'
    """
    in_range("peclet", peclet, 0.0, 1e4, low_open=True)
    in_range("biot", biot, 0.0, 1e3)
    in_range("tolerance", tolerance, 1e-4, 1.0, high_open=True)
    if biot == 0:
        return BedRecommendation("lumped", 1, 0.0, "no fluid exchange (Bi = 0)", 0.0)
    single = recommend(min(biot, 1e3), tolerance=max(tolerance, 1e-3))
    nodes = max(single.nodes if single.model == "1-D" else 5, 5)
    measured = measured_lumped_error(peclet, biot, measurements)
    if not math.isnan(measured):
        model = "lumped" if measured <= tolerance else "1-D"
        return BedRecommendation(model, 1 if model == "lumped" else nodes, measured,
                                 "measured", single.lumped_error)
    if biot <= PAPER_LUMPED_BIOT:
        return BedRecommendation("lumped", 1, math.nan, "paper bound (Bi <= 1e-3)",
                                 single.lumped_error)
    model = "lumped" if single.model == "lumped" else "1-D"
    return BedRecommendation(model, 1 if model == "lumped" else nodes, math.nan,
                             "single particle", single.lumped_error)


def describe_table(rows, tolerance: float = 0.05) -> str:
    """Markdown: the recommendation at each measured point of ``rows``."""
    lines = [f"`coupling.recommend.recommend_bed(peclet, biot, tolerance={tolerance:g})` on the "
             "points just measured:", "", "| Pe | Bi | lumped error in the bed | model |",
             "|---:|---:|---:|---|"]
    for row in rows:
        choice = recommend_bed(row["peclet"], row["biot"], tolerance, measurements=rows)
        lines.append(f"| {row['peclet']:g} | {row['biot']:g} | "
                     f"{choice.estimated_flux_error:.3g} | {choice.model}"
                     f"{'' if choice.model == 'lumped' else f' ({choice.nodes} nodes)'} |")
    return "\n".join(lines)


#: how far one coupling interval may go, fixed before the errors were measured
#: (benchmarks/coupling_interval_error.py): the contact heat is explicit over an interval, so
#: its Fourier-like number n dt sum G / (m c_p) (liggghts.case.ShearedBedCase.
#: contact_conduction_number, a 12-contact, 5 %-overlap bound) stays below this ...
INTERVAL_CONDUCTION_NUMBER = 0.01
#: ... and the contact list is held for an interval, so the strain per interval (the contact
#: network changes over strains of order 0.1) stays below this
INTERVAL_STRAIN = 1e-3
#: and never more DEM steps than this
INTERVAL_MAX = 1000
#: ... and, added after the first 80 rows were measured (lees_edwards_interval_reference.json:
#: every error there lies below 1.6 n / tau_f), n at most this fraction of a particle's
#: exchange time with the fluid tau_f = 2/3 Pi steps-per-strain (Pi = Pe / Bi, Eq. 22; in
#: DEM steps): 1.6 x 6e-4 < 1e-3. Fixed before it was tried on scenes it was not read from
#: (benchmarks/coupling_interval_error.py --validate)
INTERVAL_EXCHANGE_FRACTION = 6e-4


def coupling_interval(case) -> int:
    """DEM steps per coupling step that the scene of ``case`` (a
    :class:`liggghts.case.ShearedBedCase`) needs, no fewer: the largest n with n times the
    contact conduction number <= :data:`INTERVAL_CONDUCTION_NUMBER`, n times the strain
    per step <= :data:`INTERVAL_STRAIN` and n <= :data:`INTERVAL_EXCHANGE_FRACTION` times the
    exchange time with the fluid (at most :data:`INTERVAL_MAX`, at least 1). For an
    ensemble, the smallest of its states' (:func:`ensemble_interval`). Measured against
    coupling every step on the same trajectory (benchmarks/coupling_interval_error.py,
    coupling/README.md).

    >>> from liggghts.case import ShearedBedCase
    >>> [coupling_interval(ShearedBedCase(peclet=pe, biot=1e-4, shear_rate_dimensionless=rate))
    ...  for rate in (1e-2, 1e-4) for pe in (0.01, 100.0)]
    [1, 4, 12, 400]
    >>> coupling_interval(ShearedBedCase(peclet=0.01, biot=25.0, shear_rate_dimensionless=1e-4))
    1
    """
    by_conduction = INTERVAL_CONDUCTION_NUMBER / case.contact_conduction_number
    by_strain = INTERVAL_STRAIN * case.steps_per_strain
    by_exchange = INTERVAL_EXCHANGE_FRACTION * exchange_steps(case)
    return int(max(1, min(INTERVAL_MAX, math.floor(min(by_conduction, by_strain, by_exchange)
                                                   + 1e-9))))


def exchange_steps(case) -> float:
    """tau_f = 2/3 Pi steps-per-strain: a particle's exchange time with the fluid in DEM steps
    (m c_p / (alpha S) = rho c_p d_p / (6 alpha), over the DEM step; inf without fluid)."""
    return 2.0 / 3.0 * case.pi_number * case.steps_per_strain


def ensemble_interval(cases) -> int:
    """The coupling interval of K thermal states on one trajectory: the smallest state's."""
    return min(coupling_interval(case) for case in cases)


#: the measured error of coupling the Lees-Edwards bed every n DEM steps against every step on
#: the same trajectory (benchmarks/coupling_interval_error.py; provenance inside)
INTERVAL_REFERENCE = Path(__file__).resolve().parent / "lees_edwards_interval_reference.json"
#: what a coupling interval may cost in q_cond, relative to coupling every DEM step (issue 20)
INTERVAL_TOLERANCE = 1e-3


def interval_reference(path: str | Path = INTERVAL_REFERENCE) -> dict:
    """The measured coupling-interval errors: ``provenance`` and ``rows`` (gamma_dot, Pe, Bi,
    n, the scene's n, mean and largest-sample relative q_cond error); each row with
    ``passes``: whether its mean error is within :data:`INTERVAL_TOLERANCE`."""
    data = json.loads(Path(path).read_text())
    for row in data["rows"]:
        row["passes"] = row["mean_error"] <= INTERVAL_TOLERANCE
    return data
