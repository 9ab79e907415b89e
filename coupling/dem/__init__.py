"""The DEM sides of the coupling loop (coupling.loop): what moves the particles, behind one
small protocol (side.DemSide). lammps: the paper's Lees-Edwards bed (LAMMPS in a child
process); mock: scripted contacts for the loop's unit tests; contacts: the contact list of a
sheared periodic box."""
