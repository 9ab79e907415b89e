"""q_cond of region B under the two contact rules, and the conventions the paper leaves open,
measured on real beds (pyutils.bed_fluxes, docs in its module docstring).

For each bed (LAMMPS Lees-Edwards and LIGGGHTS rough walls, both coupled to parscale, phi =
0.64, gamma_dot = 0.1, Pe = 1, Bi = 2, the case's start packing), after ``--strain`` strain units
one snapshot is reduced with

* the coupled temperatures (surface temperatures conduct, Eq. 10);
* an imposed linear field T_bot .. T_top across B, A and C held (a low-Bi proxy);
* an isothermal B at T_f, A and C held (no conduction inside B: the correct answer is 0),

each with ``both_in_region`` (default: both particles free particles of B) and ``midpoint``
(contact midpoint in B), over q_s of Eq. 15. Also printed per bed: q_conv/q_s with the particle
mass (Eq. 9 as implemented) and with m_eff = m/2, and q_s over B's height against over H.

Usage: ``OPENBLAS_NUM_THREADS=1 LAMMPS_PYTHON=.venv-lammps/bin/python .venv/bin/python
benchmarks/region_b_fluxes.py [--lateral 6] [--strain 4]``.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from coupling.bed import CoupledBed
from coupling.lees_edwards import LeesEdwardsCoupledBed
from liggghts.case import ShearedBedCase
from pyutils import bed_fluxes as bf


def measure(case, bed_type, directory, strain):
    with bed_type(case, directory) as bed:
        bed.advance(int(round(strain * case.steps_per_strain)))
        snap = bed.snapshot()
    low, high = case.region_b_bounds
    region, volume = (low, high), (high - low) * case.box_length * case.box_width
    box = [case.box_length, case.box_height, case.box_width]
    y = snap.positions[:, 1]
    held = {"top": y >= high, "bottom": y <= low}
    free = snap.types == 1
    contacts = bf.find_contacts(snap.positions, snap.radii, box)
    fields = {"coupled (surface T)": snap.surface_temperature.copy()}
    linear = case.temperature_bottom + (case.temperature_top - case.temperature_bottom) * \
        (y - low) / (high - low)
    isothermal = np.full(y.size, case.fluid_temperature)
    for field in (linear, isothermal):
        field[held["top"] | (snap.types == 2)] = case.temperature_top
        field[held["bottom"] | (snap.types == 3)] = case.temperature_bottom
    fields["linear across B"] = linear
    fields["isothermal B at T_f"] = isothermal
    q_s = case.reference_flux
    rows = []
    for name, T in fields.items():
        values = [bf.conductive_flux(contacts, snap.positions, T, case.thermal_conductivity,
                                     region, volume, rule=rule, free=free)[1] / q_s
                  for rule in bf.CONTACT_RULES]
        rows.append((name, *values))
    conv = bf.convective_flux(snap.masses, case.heat_capacity, snap.mean_temperature,
                              snap.velocities, snap.positions, region, volume)
    return rows, conv.flux[1] / q_s, len(contacts)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--lateral", type=int, default=6)
    parser.add_argument("--strain", type=float, default=4.0)
    args = parser.parse_args(argv)
    case = ShearedBedCase(length_ratio=args.lateral, width_ratio=args.lateral,
                          shear_rate_dimensionless=0.1, peclet=1.0, biot=2.0,
                          initial_profile="fin")
    low, high = case.region_b_bounds
    print(f"phi {case.volume_fraction}, gamma_dot 0.1, Pe 1, Bi 2, {args.lateral} x 15 x "
          f"{args.lateral} d_p, {args.strain:g} strain units; q / q_s (Eq. 15 over B's "
          f"{(high - low) / case.particle_diameter:g} d_p)")
    print("| bed | temperature field | both particles in B (default) | midpoint in B |")
    print("|---|---|---:|---:|")
    with tempfile.TemporaryDirectory() as folder:
        for label, bed_type in (("Lees-Edwards", LeesEdwardsCoupledBed),
                                ("rough walls", CoupledBed)):
            rows, conv, count = measure(case, bed_type, Path(folder) / label.replace(" ", "_"),
                                        args.strain)
            for name, both, midpoint in rows:
                print(f"| {label} ({count} contacts) | {name} | {both:.4f} | {midpoint:.4f} |")
            print(f"| {label} | q_conv/q_s, particle mass (m_eff = m/2 gives half) | "
                  f"{conv:.4f} | {conv / 2:.4f} |")
    print(f"q_s over B's height ({(high - low) / case.particle_diameter:g} d_p) / q_s over H "
          f"({case.bed_height / case.particle_diameter:g} d_p) = "
          f"{case.bed_height / (high - low):.4f}")
    print(f"Pi = Pe/Bi = {case.pi_number:g}; Eq. 22 as printed, rho c_p d_p gamma / alpha = "
          f"{case.particle_density * case.heat_capacity * case.particle_diameter * case.shear_rate / case.heat_transfer_coefficient:g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
