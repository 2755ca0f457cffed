/* The FMI 2.0 wrapper (fmi2_model.c, unchanged) with its functions named
 * nm2_fmi2...: the FMI 3.0 build compiles this file instead of fmi2_model.c, so
 * that its own fmi3... functions (fmi3_model.c) can call the FMI 2.0 ones without
 * exporting a second FMI API (fmi2_prefix.h says how). */
#include "fmi2_prefix.h"
#include "fmi2_model.c"
