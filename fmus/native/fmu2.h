/* The FMI 2.0 co-simulation layer of the native (no Python) FMUs: fmu2.c implements every
 * fmi2 function once over the model hooks of fmu_model.h (the standard-neutral interface
 * that fmu3.c, the FMI 3.0 layer, implements too); the call-sequence states, the logger
 * and the FMU state are described there and in fmu2.c.
 */
#ifndef FLEXPM_FMU2_H
#define FLEXPM_FMU2_H

#include "fmi2Functions.h"
#include "fmu_model.h"

#endif
