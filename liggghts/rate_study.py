"""The stiffest gamma_dot (paper: 1e-3) started from a softer run's measured steady profile.

cost_estimates.md: at gamma_dot = 1e-3 a strain unit costs 4e4 DEM steps, so a bed started
from the expected profile must not wait for the slow transport across H. :func:`run_from_profile`
starts region B from the mean theta(y*) of a stored result (linear interpolation between its
bins, the end bins held flat), samples every 1/samples_per_strain strain units from the start
(no blind settling: the settling is measured), stops at ``strain`` or at ``wall_budget`` seconds,
and rewrites ``out_json`` after every ``checkpoint`` samples, so a killed run leaves a reduced
result. The JSON holds the usual :func:`liggghts.measure.reduce_snapshots` result plus
``profile_series`` (theta per bin per sample) for the settling analysis in :func:`settling`.

Usage: ``python -m liggghts.rate_study FIGURE START_JSON OUT_JSON STRAIN WALL_BUDGET_S``
(FIGURE = fig5_low_biot | fig6_high_biot, lateral size 6 d_p as in the stage's full mode).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from liggghts.bed import ShearedBed
from liggghts.case import CASES, ShearedBedCase, figure_spec
from liggghts.measure import morphology_fits, reduce_snapshots
from pyutils import bed_fluxes as bf
from pyutils.cli import main_wrapper
from pyutils.io import claim_folder, write_json_atomic
from pyutils.validation import positive


def profile_function(case: ShearedBedCase, stored: dict):
    """T(y) [K] interpolating the stored mean profile theta(y*) over region B."""
    profile = stored["profile"]
    y_star = np.asarray(profile["y_star"])
    temperature = np.asarray(profile["theta"]) + case.fluid_temperature
    low = case.region_b_bounds[0]

    def initial(y):
        return np.interp((np.asarray(y) - low) / case.particle_diameter, y_star, temperature)

    return initial


def run_from_profile(case: ShearedBedCase, directory, start: dict, *, strain: float,
                     wall_budget: float, out_json, samples_per_strain: float = 2.0,
                     checkpoint: int = 4, bins: int = 13, extra: dict | None = None) -> dict:
    started = time.perf_counter()
    every = max(int(round(case.steps_per_strain / samples_per_strain)), 1)
    samples = max(int(round(strain * samples_per_strain)), 4)
    low, high = case.region_b_bounds
    edges = np.linspace(low, high, bins + 1)
    snapshots, series = [], []
    result = None

    def reduce():
        # averages over the second half only: the first half is the settling (measured from
        # profile_series, see settling()); MSER on the total flux cannot see a slow drift of
        # the temperature profile
        half = len(snapshots) // 2 if len(snapshots) >= 16 else 0
        out = reduce_snapshots(case, snapshots[half:], bins=bins,
                               wall_time=time.perf_counter() - started,
                               settle_strain=snapshots[half].step / case.steps_per_strain,
                               steps=snapshots[-1].step)
        out["strain_all"] = [snap.step / case.steps_per_strain for snap in snapshots]
        out["engine"] = "LIGGGHTS rough walls"
        out["started_from"] = {"shear_rate_dimensionless":
                               start["case"]["shear_rate_dimensionless"],
                               "theta": start["profile"]["theta"]}
        out["profile_series"] = series
        out.update(extra or {})
        write_json_atomic(out_json, out)
        return out

    with ShearedBed(case, directory, initial_temperature=profile_function(case, start)) as bed:
        for index in range(samples):
            bed.advance(every)
            snap = bed.snapshot()
            snapshots.append(snap)
            inside = snap.types == 1
            series.append((bf.mean_profile(snap.positions[inside, 1], snap.temperatures[inside],
                                           edges)[1] - case.fluid_temperature).tolist())
            elapsed = time.perf_counter() - started
            if len(snapshots) >= 8 and (index % checkpoint == checkpoint - 1):
                result = reduce()
                print(f"{index + 1}/{samples} samples, {elapsed:.0f} s", flush=True)
            if elapsed > wall_budget and len(snapshots) >= 8:
                break
    return reduce()


def _strain(result: dict) -> np.ndarray:
    return np.asarray(result.get("strain_all", result["strain"]))


def window_profiles(result: dict, windows: int = 4):
    """Mean profile and batch-mean error in consecutive strain windows (the settling)."""
    series = np.asarray(result["profile_series"])
    strain = _strain(result)
    out = []
    for chunk in np.array_split(np.arange(len(series)), windows):
        block = series[chunk]
        error = np.array([bf.batch_means(column, batches=4).standard_error
                          for column in block.T])
        out.append({"strain": (float(strain[chunk[0]]), float(strain[chunk[-1]])),
                    "theta": block.mean(axis=0).tolist(), "standard_error": error.tolist()})
    return out


def continued(first: dict, second: dict) -> dict:
    """One run from a run ``first`` and its continuation ``second`` (started from first's last
    mean profile, ``python -m liggghts.rate_study FIGURE FIRST.json SECOND.json ...``): the
    profile series of both on one strain axis counted from first's start; fluxes, velocity
    and the reduced profile are second's (the later, better-settled part)."""
    out = json.loads(json.dumps(second))
    offset = float(_strain(first)[-1])
    out["profile_series"] = list(first["profile_series"]) + list(second["profile_series"])
    out["strain_all"] = _strain(first).tolist() + (_strain(second) + offset).tolist()
    out["strain"] = (np.asarray(second["strain"]) + offset).tolist()
    out["steps"] = first["steps"] + second["steps"]
    out["wall_time_s"] = first["wall_time_s"] + second["wall_time_s"]
    out["continued_from_strain"] = offset
    return out


def settled(result: dict) -> dict:
    """A copy of ``result`` whose profile, conductive flux and fits are averaged over the
    second half of the run only (from profile_series and the flux series), 8 batch means."""
    out = json.loads(json.dumps(result))
    series = np.asarray(result["profile_series"])
    half = len(series) // 2
    tail = series[half:]
    out["profile"]["theta"] = tail.mean(axis=0).tolist()
    out["profile"]["standard_error"] = [
        max(bf.batch_means(column, batches=8).standard_error, 1e-3) for column in tail.T]
    conduction = bf.batch_means(np.asarray(result["series"]["conductive"])[-len(tail):],
                                batches=8)
    out["conductive_flux"] = {"mean": conduction.mean,
                              "standard_error": conduction.standard_error}
    total = np.asarray(result["series"]["conductive"]) + np.asarray(result["series"]["convective"])
    total = bf.batch_means(total[-len(tail):], batches=8)
    out["total_flux"] = {"mean": total.mean, "standard_error": total.standard_error}
    strain = _strain(result)
    out["averaged_strain"] = [float(strain[half]), float(strain[-1])]
    out["fit"] = morphology_fits(out["profile"], result["case"]["biot"])
    # slow fluctuations (rough-wall beds at 1e-3: correlation ~ 15 strain units) make batch
    # means of a few strain too optimistic: g* from each quarter of the averaged half shows
    # the spread a longer run would average over
    quarters = np.array_split(tail, 4)
    morphologies = [morphology_fits({**out["profile"], "theta": q.mean(axis=0).tolist()},
                                    result["case"]["biot"])["paper"]["morphology"]
                    for q in quarters if len(q)]
    out["fit"]["paper"]["quarter_spread"] = [float(min(morphologies)), float(max(morphologies))]
    return out


def cooling_ratio(result: dict) -> float:
    """Heat the fluid takes from the upper half of B over the mean flux through B: the
    mean-field fin measure of whether cooling matters (<< 1: conduction-dominated, linear
    profile). Cooling per area = n alpha S sum theta dy with n = 6 phi / (pi d^3) and
    alpha S = pi Bi lambda_p d; flux = |total flux| (Eqs. 9 + 10)."""
    case = result["case"]
    profile = result["profile"]
    theta = np.asarray(profile["theta"])
    y_star = np.asarray(profile["y_star"])
    d, conductivity = case["particle_diameter"], case["thermal_conductivity"]
    upper = y_star > 0.5 * profile["height_star"]
    dy = profile["height_star"] * d / len(theta)
    cooling = 6.0 * case["volume_fraction"] * case["biot"] * conductivity / d ** 2 \
        * float(np.sum(theta[upper])) * dy
    return cooling / abs(result["total_flux"]["mean"] * result["reference_flux"])


def relaxation_fit(result: dict, block: int = 4, skip_strain: float = 2.0) -> dict:
    """theta_i(t) = theta_inf_i + A_i exp(-t / tau), one tau for all bins, least squares on
    block means of ``block`` samples after ``skip_strain`` (the mechanical start): a model
    of the slowest thermal mode, to extrapolate a run that has not settled. Returns tau
    [strain], theta_inf per bin and the rms residual [K]; tau at the grid's end (1e4) means
    no decay is resolved (a straight drift)."""
    series = np.asarray(result["profile_series"])
    strain = _strain(result)
    keep = strain > skip_strain
    series, strain = series[keep], strain[keep]
    m = len(strain) // block
    t = strain[:m * block].reshape(m, block).mean(axis=1)
    y = series[:m * block].reshape(m, block, -1).mean(axis=1)
    best = None
    for tau in np.geomspace(1.0, 1e4, 400):
        basis = np.column_stack([np.ones_like(t), np.exp(-(t - t[-1]) / tau)])
        coefficients, residual, *_ = np.linalg.lstsq(basis, y, rcond=None)
        sse = float(np.sum((basis @ coefficients - y) ** 2))
        if best is None or sse < best[0]:
            best = (sse, tau, coefficients)
    sse, tau, coefficients = best
    return {"tau": float(tau), "theta_inf": coefficients[0].tolist(),
            "theta_end": (coefficients[0] + coefficients[1]).tolist(),
            "rms_residual": float(np.sqrt(sse / y.size)), "strain_range": [float(t[0]),
                                                                           float(t[-1])]}


@main_wrapper("python -m liggghts.rate_study")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m liggghts.rate_study", allow_abbrev=False,
                                     description=__doc__.splitlines()[0])
    parser.add_argument("figure", choices=sorted(p.stem for p in CASES.glob("*.toml")))
    parser.add_argument("start_json", type=Path, help="the softer run's result (its profile)")
    parser.add_argument("out_json", type=Path, help="result, rewritten at every checkpoint")
    parser.add_argument("strain", type=float, help="strain units to run, > 0")
    parser.add_argument("wall_budget", type=float, help="wall-time budget [s], > 0")
    args = parser.parse_args(argv)
    for name in ("strain", "wall_budget"):
        positive(name.upper(), getattr(args, name))
    try:
        start = json.loads(args.start_json.read_text())
        start["profile"]["theta"], start["case"]["shear_rate_dimensionless"]
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"START_JSON {args.start_json}: not a readable sheared-bed result "
                         f"({type(error).__name__}: {error})") from None
    spec = figure_spec(args.figure)
    paper_g = spec.pop("paper_g")
    case = ShearedBedCase(volume_fraction=0.64, shear_rate_dimensionless=1e-3, length_ratio=6,
                          width_ratio=6, **spec)
    out_json = args.out_json
    runs = claim_folder(out_json.parent / "runs" / out_json.stem, force=True)  # only its own
    run_from_profile(case, runs, start, strain=args.strain, wall_budget=args.wall_budget,
                     out_json=out_json, extra={"paper_morphology": paper_g})
    return 0


if __name__ == "__main__":
    sys.exit(main())
