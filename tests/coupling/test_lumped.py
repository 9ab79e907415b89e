"""Issue 4's lumped point on the one loop (coupling.lumped) against issue 4's own driver
(liggghts.measure: LIGGGHTS integrating Temp, A and C held from Python before each step), with
the real LIGGGHTS on a 4 x 15 x 4 d_p bed at gamma_dot = 0.1, phi = 0.64."""
import pytest

from coupling.bed import CouplingOptions
from coupling.lumped import measure_lumped_point
from coupling_helpers import needs_liggghts
from liggghts.case import ShearedBedCase
from liggghts.measure import measure_point

pytestmark = [pytest.mark.liggghts, needs_liggghts]

BED = dict(length_ratio=4, width_ratio=4, shear_rate_dimensionless=1e-1, volume_fraction=0.64)
PLAN = dict(settle_strain=0.5, average_strain=2.0, samples_per_strain=5)


@pytest.mark.parametrize("peclet, biot, profile, bound", [
    (0.01, 0.0, "linear", 1e-12),  # no fluid: the same arithmetic (measured 0)
    (100.0, 2.0, "fin", 1e-4)])  # parscale's implicit fluid term against LIGGGHTS' explicit
def test_the_loop_gives_issue_4s_point(tmp_path, peclet, biot, profile, bound):
    """Region B's fluxes, energy balance and g* fits of the loop's lumped point equal those of
    issue 4's driver: to round-off without fluid, and at Bi = 2 within 1e-4 relative (measured
    1.1e-5 for q_cond, 1.7e-5 for q_conv; their standard errors are ~2 % and ~60 %)."""
    case = ShearedBedCase(peclet=peclet, biot=biot, initial_profile=profile, **BED)
    issue4 = measure_point(case, tmp_path / "issue4", **PLAN)
    loop = measure_lumped_point(case, tmp_path / "loop", **PLAN)
    for key in ("conductive_flux", "convective_flux", "total_flux"):
        assert loop[key]["mean"] == pytest.approx(issue4[key]["mean"], rel=bound, abs=1e-15)
    assert loop["samples"] == issue4["samples"] and loop["steps"] == issue4["steps"]
    assert loop["energy_balance_b"]["closed"] and issue4["energy_balance_b"]["closed"]
    assert loop["boundary_flux"] == pytest.approx(issue4["boundary_flux"], rel=1e-3)
    if biot > 0:
        assert loop["fit"]["paper"]["morphology"] == pytest.approx(
            issue4["fit"]["paper"]["morphology"], rel=bound)
    assert loop["loop"]["scheme"] == "lumped"


def test_only_lumped_particles(tmp_path):
    case = ShearedBedCase(peclet=1.0, biot=0.1, **BED)
    with pytest.raises(ValueError, match="options.scheme = 'compact4'"):
        measure_lumped_point(case, tmp_path, options=CouplingOptions(), **PLAN)
