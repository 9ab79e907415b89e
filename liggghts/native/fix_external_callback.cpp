// Registers a C callback on a LIGGGHTS 3.8 "fix external pf/callback" from outside C++.
//
// Debian's LIGGGHTS 3.8 has FixExternal::set_callback, but its C library interface
// (library.h) has no function to reach it (LAMMPS added lammps_set_fix_external_callback
// only in 2020). This one function is that missing piece: with it, LIGGGHTS calls the
// coupling layer inside one "run N" at post_force of every n-th step, instead of Python
// driving "run 1" per step (whose setup costs ~6 % of a 4000-particle step).
#include <cstdio>

#include "lammps.h"
#include "atom.h"
#include "modify.h"
#include "fix.h"
#include "fix_external.h"
#include "output.h"
#include "update.h"
#include "neighbor.h"
#include "fix_property_atom.h"

using namespace LAMMPS_NS;

extern "C" int coupling_set_fix_external_callback(void *handle, const char *fix_id,
                                                  FixExternal::FnPtr callback, void *caller)
{
  LAMMPS *lmp = static_cast<LAMMPS *>(handle);
  if (!lmp || !lmp->modify) return -1;
  const int index = lmp->modify->find_fix(fix_id);
  if (index < 0) return -2;  // no fix with that id
  FixExternal *fix = dynamic_cast<FixExternal *>(lmp->modify->fix[index]);
  if (!fix) return -3;  // the fix is not of style external
  fix->set_callback(callback, caller);
  return 0;
}

// A callback LIGGGHTS calls every step but that reaches its target only while armed: the
// coupling's join (coupling.dem.script) is needed only on the step after an exchange that
// runs beside LIGGGHTS, and a Python call on every other step (and on every step of the
// script's uncoupled runs) would cost ~3 us each. ``gate`` is the caller's {target, armed}.
struct CouplingGate {
  FixExternal::FnPtr target;
  int armed;
};

static void coupling_gate(void *caller, bigint step, int nlocal, int *ids, double **x,
                          double **f)
{
  CouplingGate *gate = static_cast<CouplingGate *>(caller);
  if (gate->armed) gate->target(caller, step, nlocal, ids, x, f);
}

extern "C" int coupling_set_gated_callback(void *handle, const char *fix_id,
                                           CouplingGate *gate)
{
  return coupling_set_fix_external_callback(handle, fix_id, coupling_gate, gate);
}

// atom->nmax: it grows (and LIGGGHTS reallocates every per-atom array, the fixes' included)
// exactly when more local + ghost atoms arrive than fit, so an unchanged nmax and nlocal tell
// the coupling that the numpy views it holds on Temp, heatFlux, x ... are still valid.
extern "C" int coupling_atom_nmax(void *handle)
{
  LAMMPS *lmp = static_cast<LAMMPS *>(handle);
  return (lmp && lmp->atom) ? lmp->atom->nmax : -1;
}

// Line-buffers LIGGGHTS' screen and log files. error->one prints its ERROR line with fprintf
// and then calls MPI_Abort, which ends the process without flushing stdio: into a fully
// buffered file (-screen FILE) the reason was lost ("exited with status 1", a seed that is
// not a prime > 10000). glibc's setvbuf(_IOLBF) with no buffer keeps the stream's buffer and
// only makes every newline flush it, so this is safe after LIGGGHTS has written its banner.
extern "C" int coupling_line_buffered(void *handle)
{
  LAMMPS *lmp = static_cast<LAMMPS *>(handle);
  if (!lmp) return -1;
  FILE *streams[] = {lmp->screen, lmp->logfile};
  for (FILE *stream : streams)
    if (stream) setvbuf(stream, NULL, _IOLBF, 0);
  return 0;
}

// What could read Temp at the end of the current step, called from the coupling's callback
// at post_force (coupling.dem.script: the particle step may run beside LIGGGHTS' next step
// only where nothing before that step's contact conduction reads the surface temperatures),
// as bits: 1, output at this step (thermo, a dump, a restart file: Output::next); 2, the last
// step of this run (commands after the run may read Temp); 4, a fix's end_of_step is due at
// this step (ave/time, print, ... which may read Temp). Above the three bits, the number of
// neighbour list builds so far: LIGGGHTS moves, adds and deletes atoms in its arrays only on
// a step that builds them (and in commands between runs, after which the run's set-up builds
// them), so an unchanged count tells the coupling that the atoms' local order is unchanged.
extern "C" long long coupling_step_reads(void *handle)
{
  LAMMPS *lmp = static_cast<LAMMPS *>(handle);
  if (!lmp || !lmp->update || !lmp->modify || !lmp->output || !lmp->neighbor) return -1;
  const bigint step = lmp->update->ntimestep;
  long long reads = 0;
  if (lmp->output->next == step) reads |= 1;
  if (lmp->update->laststep == step) reads |= 2;
  Modify *modify = lmp->modify;
  for (int i = 0; i < modify->nfix; i++) {
    Fix *fix = modify->fix[i];
    if ((modify->fmask[i] & FixConst::END_OF_STEP) && fix->nevery > 0
        && step % fix->nevery == 0)
      reads |= 4;
  }
  return reads | (static_cast<long long>(lmp->neighbor->ncalls) << 3);
}

// Forward communication of a per-atom property (the coupling writes Temp into the owned atoms
// at post_force, after LIGGGHTS has sent them to the ghost atoms of periodic images and
// other ranks this step: the ghosts must get the new values before any fix conducts).
extern "C" int coupling_forward_comm(void *handle, const char *fix_id)
{
  LAMMPS *lmp = static_cast<LAMMPS *>(handle);
  if (!lmp || !lmp->modify) return -1;
  const int index = lmp->modify->find_fix(fix_id);
  if (index < 0) return -2;
  FixPropertyAtom *fix = dynamic_cast<FixPropertyAtom *>(lmp->modify->fix[index]);
  if (!fix) return -3;
  fix->do_forward_comm();
  return 0;
}
