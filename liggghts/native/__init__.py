"""Native helpers for Debian's LIGGGHTS 3.8 that its C library interface lacks (C++ sources,
compiled on first use; see :mod:`liggghts.callback`)."""
