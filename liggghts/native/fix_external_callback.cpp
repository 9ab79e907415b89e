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
