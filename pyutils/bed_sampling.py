"""One sampling pipeline for a sheared-bed point, both engines: snapshot -> fluxes -> series ->
steady-state start -> batch means, with one result schema (pure functions, no I/O).

Forgber et al. (2017), Sect. 2.4 and 4: "After a certain shear deformation, the flow has
converged into a statistical quasi-steady state, in which convective and conductive fluxes
through the bed (i.e., region B) can be averaged". The measuring code of the LIGGGHTS bed
(:mod:`liggghts.measure`), of the coupled beds (:mod:`coupling.measure`, rough walls and
Lees-Edwards) settles, then per sample calls :func:`snapshot_fluxes` and
:meth:`Samples.add`, and reduces with :func:`steady_average`:

* :func:`snapshot_fluxes`: q^cond of Eq. 10 under both contact rules of
  :data:`pyutils.bed_fluxes.CONTACT_RULES` (``conductive``: both particles free particles of B,
  the default; ``conductive_midpoint``), q^conv of Eqs. 9, 12-13 (``convective``, ``drift``,
  ``count``), Q^trans of Eq. 11 (``transferred``) of region B, not normalised;
* :class:`Samples`: the series and the binned profiles, in sample order; its :meth:`~Samples.state`
  is plain JSON (a checkpoint holds it, :meth:`Samples.from_state` resumes it);
* :func:`steady_average`: the MSER start on the total flux (at least ``minimum`` samples kept),
  batch means (``batches``), Eq. 14 weighting for q^conv, the mean profiles with their errors.

The result schema (keys of :func:`steady_average`; the measuring modules add their own
engine-specific blocks, e.g. the energy balance, the fits):

    samples, steady_start_sample, strain, reference_flux, contact_rule,
    series {conductive, conductive_midpoint, convective, drift, count, transferred} (q / q_s),
    conductive_flux, conductive_flux_midpoint, convective_flux, total_flux,
    transferred_heat_rate {mean, standard_error},
    profile {y_star, height_star, theta, standard_error, theta_bottom, theta_top,
             mean_temperature, [surface_temperature]},
    [velocity {y, mean, slope_over_shear_rate, rms_deviation_over_wall_speed,
               max_deviation_over_wall_speed}],
    [self_diffusivity {value (D* = D_yy / (gamma d_p^2)), standard_error, particles, fit_strain,
                       intercept_over_d2, lag_strain, msd_over_d2}]  (pyutils.bed_diffusion)

``profile.theta`` = T - T_f of the convected (volume-averaged) temperature; the older key of the
coupled beds, ``profile.mean_temperature`` (absolute, K), is there too, and results stored
before this schema are read with :func:`upgrade`.

A ``case`` is anything with the :class:`liggghts.case.ShearedBedCase` attributes used here
(region_b_bounds, box_length, box_width, thermal_conductivity, heat_capacity,
fluid_temperature, heat_transfer_coefficient, particle_surface, particle_diameter,
reference_flux, temperature_top, temperature_bottom, shear_rate, wall_speed).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from pyutils import bed_diffusion
from pyutils import bed_fluxes as bf

#: what ``conductive_flux`` counts in results of this schema (pyutils.bed_fluxes.contact_mask)
CONTACT_RULE = "both_in_region"
#: the scalar series of one sample (snapshot_fluxes' keys)
SERIES = ("conductive", "conductive_midpoint", "convective", "drift", "count", "transferred")


def region_volume(case) -> float:
    """V of region B [m3] (Eqs. 9, 10): (y_high - y_low) L_x L_z."""
    low, high = case.region_b_bounds
    return (high - low) * case.box_length * case.box_width


def snapshot_fluxes(case, positions, velocities, radii, masses, free, conduction_temperature,
                    convection_temperature, box_lengths, contacts=None) -> dict:
    """The fluxes of region B in one snapshot [W m-2, W], not normalised.

    ``free``: a boolean per particle, True for particles that are not held (the bed spheres;
    False for rough-wall spheres). ``conduction_temperature``: what contacts conduct between
    (the surface temperature; also used for Eq. 11); ``convection_temperature``: T_vol,avg of
    Eq. 9. ``contacts``: a :class:`pyutils.bed_fluxes.Contacts` if found already."""
    region = tuple(case.region_b_bounds)
    volume = region_volume(case)
    if contacts is None:
        contacts = bf.find_contacts(positions, radii, box_lengths)
    conduction = {rule: float(bf.conductive_flux(contacts, positions, conduction_temperature,
                                                 case.thermal_conductivity, region, volume,
                                                 rule=rule, free=free)[1])
                  for rule in bf.CONTACT_RULES}
    convection = bf.convective_flux(masses, case.heat_capacity, convection_temperature,
                                    velocities, positions, region, volume)
    transfer = bf.transferred_heat_rate(conduction_temperature, case.fluid_temperature,
                                        case.heat_transfer_coefficient, case.particle_surface,
                                        positions, region)
    return {"conductive": conduction["both_in_region"],
            "conductive_midpoint": conduction["midpoint"],
            "convective": float(convection.flux[1]), "drift": float(convection.drift[1]),
            "count": int(convection.count), "transferred": float(transfer)}


class Samples:
    """The per-sample record of a point: times, scalar series, binned profiles, the
    structure sums of each snapshot (:meth:`pyutils.bed_structure.StructureSample.state`) and the
    particles' y displacements (:class:`pyutils.bed_diffusion.DisplacementTracker`, through
    :meth:`track`), in sample order. ``state()`` / ``from_state()``: a JSON round trip
    (checkpoints)."""

    def __init__(self):
        self.times: list[float] = []
        self.series: dict[str, list] = {}
        self.profiles: dict[str, list] = {}
        self.structure: list[dict] = []
        self.displacements: bed_diffusion.DisplacementTracker | None = None

    def __len__(self) -> int:
        return len(self.times)

    def add(self, time: float, values: dict, profiles: dict | None = None,
            structure: dict | None = None) -> None:
        """One sample: ``values`` {name: number}, ``profiles`` {name: per-bin array},
        ``structure`` a JSON-ready dict (one per sample or never)."""
        self.times.append(float(time))
        if structure is not None:
            self.structure.append(structure)
        for name, value in values.items():
            self.series.setdefault(name, []).append(value if isinstance(value, (int, float))
                                                    else float(value))
        for name, value in (profiles or {}).items():
            self.profiles.setdefault(name, []).append(
                [None if not math.isfinite(v) else float(v) for v in np.asarray(value, float)])

    def track(self, ids, heights, period: float | None = None) -> None:
        """The heights y [m] of the bed particles ``ids`` at this sample (call once per sample,
        beside :meth:`add`): their unwrapped displacements give D* (:func:`steady_average`).
        ``period``: the box's period in y, None for a box with walls."""
        if self.displacements is None:
            self.displacements = bed_diffusion.DisplacementTracker(period)
        self.displacements.add(ids, heights)

    def array(self, name: str) -> np.ndarray:
        return np.asarray(self.series[name], float)

    def profile_array(self, name: str) -> np.ndarray:
        return np.array([[np.nan if v is None else v for v in row]
                         for row in self.profiles[name]], float)

    def state(self) -> dict:
        return {"times": list(self.times), "series": {k: list(v) for k, v in self.series.items()},
                "profiles": {k: [list(row) for row in v] for k, v in self.profiles.items()},
                "structure": list(self.structure),
                "displacements": None if self.displacements is None
                else self.displacements.state()}

    @classmethod
    def from_state(cls, state: dict) -> "Samples":
        samples = cls()
        samples.times = [float(t) for t in state["times"]]
        samples.series = {k: list(v) for k, v in state["series"].items()}
        samples.profiles = {k: [list(row) for row in v] for k, v in state["profiles"].items()}
        samples.structure = list(state.get("structure", []))
        if state.get("displacements"):  # absent in checkpoints written before D* was measured
            samples.displacements = bed_diffusion.DisplacementTracker.from_state(
                state["displacements"])
        return samples


def steady_window(total, minimum: int = 8) -> int:
    """First sample of the averaged window: the MSER start of ``total``
    (:func:`pyutils.bed_fluxes.steady_state_start`), moved back so that at least ``minimum``
    samples are kept."""
    start = bf.steady_state_start(total)
    if len(total) - start < minimum:
        start = max(len(total) - minimum, 0)
    return int(start)


def average(values, start: int, batches: int, weights=None) -> dict:
    """{mean, standard_error} of ``values[start:]`` by batch means (weighted: Eq. 14)."""
    result = bf.batch_means(np.asarray(values, float)[start:], batches=batches,
                            weights=None if weights is None else np.asarray(weights)[start:])
    return {"mean": result.mean, "standard_error": result.standard_error}


#: a window drifts when the means of its two halves differ beyond this two-sided confidence
#: (issue 21). A first rule, |difference| > 2 standard errors, treated the error as known; it
#: is estimated from 4 batches a half, and on white noise of the windows' length that rule
#: flagged 9 % (measured, 4,000 series), not 5 %: the threshold is Student's t instead
DRIFT_CONFIDENCE = 0.95


def window_drift(values, start: int, batches: int = 8) -> dict:
    """Whether ``values[start:]`` (a flux series over the averaging window) drifts: the mean
    of its second half less that of its first, the standard error of that difference (batch
    means, ``batches // 2`` in each half), ``threshold`` (Student's t at DRIFT_CONFIDENCE,
    two-sided, with the batches' 2 (batches // 2 - 1) degrees of freedom) and ``drifting``:
    |difference| > threshold x its error. Too short a window (fewer than 4 samples a half)
    is not judged (``drifting`` False, ``judged`` False)."""
    window = np.asarray(values, float)[start:]
    half = window.size // 2
    if half < 4:
        return {"difference": math.nan, "standard_error": math.nan, "drifting": False,
                "judged": False}
    each = max(batches // 2, 2)
    first = bf.batch_means(window[:half], batches=each)
    second = bf.batch_means(window[window.size - half:], batches=each)
    difference = second.mean - first.mean
    error = math.hypot(first.standard_error, second.standard_error)
    threshold = float(stats.t.ppf(0.5 + DRIFT_CONFIDENCE / 2, 2 * (each - 1)))
    return {"difference": float(difference), "standard_error": float(error),
            "threshold": threshold, "drifting": bool(abs(difference) > threshold * error),
            "judged": True}


def paired_ratio(numerator, denominator, start: int, batches: int = 8) -> dict:
    """mean(numerator) / mean(denominator) over ``[start:]`` of two flux series sampled on one
    trajectory (two thermal states of an ensemble, coupling.states) and its standard error,
    with their covariance: batch means of both series over the same batches, the error of
    log(ratio) by the delta method, var(a)/a^2 + var(b)/b^2 - 2 cov(a, b)/(a b). Sampling
    noise the two states share (the same contacts, the same structure) cancels; independent
    runs would add it twice."""
    a = np.asarray(numerator, float)[start:]
    b = np.asarray(denominator, float)[start:]
    if a.size != b.size or a.size < 2 * batches:
        batches = max(min(a.size, b.size) // 2, 2)
    size = min(a.size, b.size) // batches * batches
    a_means = a[:size].reshape(batches, -1).mean(axis=1)
    b_means = b[:size].reshape(batches, -1).mean(axis=1)
    mean_a, mean_b = float(a.mean()), float(b.mean())
    covariance = np.cov(a_means, b_means) / batches
    relative = (covariance[0, 0] / mean_a ** 2 + covariance[1, 1] / mean_b ** 2
                - 2.0 * covariance[0, 1] / (mean_a * mean_b))
    ratio = mean_a / mean_b
    return {"ratio": ratio, "standard_error": abs(ratio) * math.sqrt(max(relative, 0.0)),
            "correlation": float(covariance[0, 1] / math.sqrt(covariance[0, 0]
                                                              * covariance[1, 1]))
            if covariance[0, 0] > 0 and covariance[1, 1] > 0 else math.nan}


def velocity_profile(case, edges, velocity) -> dict:
    """Mean u_x(y) in the bins of ``edges`` [m], its slope over region B against gamma
    (homogeneous shear: 1) and the rms and largest deviation from the fitted line over the
    wall speed."""
    low, high = case.region_b_bounds
    edges = np.asarray(edges, float)
    velocity = np.asarray(velocity, float)
    centres = 0.5 * (edges[1:] + edges[:-1])
    inside = (centres > low) & (centres < high) & np.isfinite(velocity)
    slope, offset = np.polyfit(centres[inside], velocity[inside], 1)
    deviation = velocity[inside] - (slope * centres[inside] + offset)
    return {"y": centres.tolist(), "mean": velocity.tolist(),
            "slope_over_shear_rate": float(slope / case.shear_rate),
            "rms_deviation_over_wall_speed":
                float(np.sqrt(np.mean(deviation ** 2)) / case.wall_speed),
            "max_deviation_over_wall_speed": float(np.max(np.abs(deviation)) / case.wall_speed)}


def steady_average(case, samples: Samples, *, temperature_edges, velocity_edges=None,
                   batches: int = 8, minimum: int = 8) -> dict:
    """The averaged point (the schema of this module's docstring) from ``samples`` holding the
    series of :func:`snapshot_fluxes` and the profiles ``temperature`` (T_vol,avg per bin of
    ``temperature_edges`` over B), optionally ``surface_temperature`` and ``velocity`` (u_x
    per bin of ``velocity_edges``)."""
    q_s = case.reference_flux
    normalised = {name: samples.array(name) / q_s for name in SERIES if name != "count"
                  and name != "transferred"}
    counts = samples.array("count")
    total = normalised["conductive"] + normalised["convective"]
    start = steady_window(total, minimum)
    low, high = case.region_b_bounds
    edges = np.asarray(temperature_edges, float)
    centres = 0.5 * (edges[1:] + edges[:-1])
    temperature = samples.profile_array("temperature")[start:]
    with np.errstate(all="ignore"):
        mean = np.nanmean(temperature, axis=0)
    error = np.array([bf.batch_means(column[~np.isnan(column)], batches=batches).standard_error
                      if np.count_nonzero(~np.isnan(column)) else np.nan
                      for column in temperature.T])
    error = np.maximum(np.nan_to_num(error, nan=1.0, posinf=1.0), 1e-3)
    profile = {"y_star": ((centres - low) / case.particle_diameter).tolist(),
               "height_star": (high - low) / case.particle_diameter,
               "theta": (mean - case.fluid_temperature).tolist(),
               "standard_error": error.tolist(),
               "theta_bottom": case.temperature_bottom - case.fluid_temperature,
               "theta_top": case.temperature_top - case.fluid_temperature,
               "mean_temperature": mean.tolist()}
    if "surface_temperature" in samples.profiles:
        with np.errstate(all="ignore"):
            profile["surface_temperature"] = np.nanmean(
                samples.profile_array("surface_temperature")[start:], axis=0).tolist()
    times = np.asarray(samples.times)
    result = {
        "samples": len(samples), "steady_start_sample": start,
        "strain": (times * case.shear_rate).tolist(), "reference_flux": q_s,
        "contact_rule": CONTACT_RULE,
        "series": {**{name: values.tolist() for name, values in normalised.items()},
                   "count": counts.tolist(), "transferred": samples.array("transferred").tolist()},
        "conductive_flux": average(normalised["conductive"], start, batches),
        "conductive_drift": window_drift(normalised["conductive"], start, batches),
        "conductive_flux_midpoint": average(normalised["conductive_midpoint"], start, batches),
        "convective_flux": average(normalised["convective"], start, batches, counts),  # Eq. 14
        "total_flux": average(total, start, batches),
        "transferred_heat_rate": average(samples.array("transferred"), start, batches),
        "profile": profile,
    }
    if velocity_edges is not None and "velocity" in samples.profiles:
        with np.errstate(all="ignore"):
            velocity = np.nanmean(samples.profile_array("velocity")[start:], axis=0)
        result["velocity"] = velocity_profile(case, velocity_edges, velocity)
    tracked = samples.displacements
    if tracked is not None and len(tracked):
        # a point resumed from a checkpoint older than the tracker has fewer rows: its last ones
        missing = len(samples) - len(tracked)
        result["self_diffusivity"] = bed_diffusion.self_diffusivity(
            times[missing:], tracked.array(), start=max(start - missing, 0),
            shear_rate=case.shear_rate, diameter=case.particle_diameter)
    return result


def upgrade(result: dict, fluid_temperature: float | None = None) -> dict:
    """A stored result in this schema (a copy): results written before it have
    ``conductive_flux`` from the midpoint rule, so that value becomes
    ``conductive_flux_midpoint`` as well and ``contact_rule`` says "midpoint"; a profile with
    only ``theta`` gains ``mean_temperature`` (needs T_f, from ``fluid_temperature`` or the
    stored case), one with only ``mean_temperature`` gains ``theta``."""
    out = dict(result)
    if "contact_rule" not in out:
        out["contact_rule"] = "midpoint"
        if "conductive_flux" in out:
            out.setdefault("conductive_flux_midpoint", out["conductive_flux"])
    if fluid_temperature is None and "case" in out:
        case = out["case"]
        if "temperature_top" in case and "temperature_bottom" in case:
            fluid_temperature = 0.5 * (case["temperature_top"] + case["temperature_bottom"])
    profile = out.get("profile")
    if isinstance(profile, dict) and fluid_temperature is not None:
        profile = dict(profile)
        if "theta" in profile and "mean_temperature" not in profile:
            profile["mean_temperature"] = (np.asarray(profile["theta"], float)
                                           + fluid_temperature).tolist()
        if "mean_temperature" in profile and "theta" not in profile:
            profile["theta"] = (np.asarray(profile["mean_temperature"], float)
                                - fluid_temperature).tolist()
        out["profile"] = profile
    return out
