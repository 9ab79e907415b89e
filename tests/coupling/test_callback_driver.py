"""The callback driver (LIGGGHTS calls the exchange from ``fix external``) against the run
driver (Python calls ``run n``), with the real LIGGGHTS on the small bed."""
import numpy as np
import pytest

from coupling_helpers import SMALL, needs_liggghts
from coupling.bed import CoupledBed, CouplingOptions
from coupling.fluid_exchange import ConstantExchange
from liggghts import callback
from liggghts.case import ShearedBedCase

pytestmark = [pytest.mark.liggghts, needs_liggghts,
              pytest.mark.skipif(not callback.available(), reason="the shim does not build")]

CASE = ShearedBedCase(peclet=1.0, biot=2.0, initial_profile="fin", **SMALL)


def _run(tmp_path, driver: str, interval: int, steps: int = 240):
    options = CouplingOptions(driver=driver, coupling_interval=interval)
    with CoupledBed(CASE, tmp_path / f"{driver}{interval}", options=options) as bed:
        bed.advance(steps)
        return bed.snapshot(), bed.coupling_count, bed.step_count


@pytest.mark.parametrize("interval", [1, 6])
def test_callback_driver_is_the_run_driver(tmp_path, interval):
    """Same Fig. 1 sequence, same numbers to round-off: the callback completes LIGGGHTS' Temp
    update of the step itself (Q = (m c_p (Temp - T_w) + heatFlux dt) / interval instead of
    LIGGGHTS adding heatFlux dt / m c_p to Temp first) and clears heatFlux, which
    final_integrate would otherwise add on top of the written surface temperature. Motion is
    untouched: positions are bit-identical."""
    run, run_count, run_steps = _run(tmp_path, "run", interval)
    call, call_count, call_steps = _run(tmp_path, "callback", interval)
    assert run_count == call_count == 240 // interval and run_steps == call_steps == 240
    assert np.array_equal(call.positions, run.positions)
    assert np.max(np.abs(call.profiles - run.profiles)) < 1e-9  # K; measured ~1e-13
    assert np.max(np.abs(call.surface_temperature - run.surface_temperature)) < 1e-9
    for key in ("from_top", "from_bottom", "from_fluid"):
        assert call.ledger[key] == pytest.approx(run.ledger[key], rel=1e-10)
    assert abs(call.ledger["relative_residual"]) < 1e-10
    assert np.ptp(call.profiles) > 1.0  # K: the profiles did evolve


class _FailingExchange(ConstantExchange):
    def __init__(self, fail_at: int):
        super().__init__(CASE.heat_transfer_coefficient, CASE.fluid_temperature)
        self.calls, self.fail_at = 0, fail_at

    def heat_transfer(self, particles):
        self.calls += 1
        if self.calls == self.fail_at:
            raise FloatingPointError("fluid model diverged")
        return super().heat_transfer(particles)


def test_an_error_inside_the_callback_reaches_the_caller(tmp_path):
    """An exception raised while LIGGGHTS is inside its run surfaces after the run, the
    exchange stops at the failing step and the process survives."""
    fluid = _FailingExchange(fail_at=5)
    with CoupledBed(CASE, tmp_path / "failing", fluid=fluid) as bed:
        with pytest.raises(FloatingPointError, match="fluid model diverged"):
            bed.advance(20)
        assert bed.coupling_count == 4 and fluid.calls == 5  # nothing after the failure
        assert np.all(np.isfinite(bed.solver.state))


def test_the_callback_reports_a_wrong_fix():
    from liggghts.engine import Liggghts
    engine = Liggghts()
    try:
        with pytest.raises(ValueError, match="no fix with id 'missing'"):
            callback.ExternalCallback(engine, "missing", lambda *args: None)
    finally:
        engine.close()
