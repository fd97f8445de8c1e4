/* The FMI 2.0 co-simulation layer of the native (no Python) FMUs: fmu2.c implements every
 * fmi2 function once over the model hooks of fmu_model.h (the standard-neutral interface
 * that fmu3.c, the FMI 3.0 layer, implements too); the call-sequence states, the logger
 * and the FMU state are described there and in fmu2.c. The model file includes fmu2.c
 * (model_config.h's FMU_LAYER): one translation unit per FMU (fmu_model.h says why).
 */
#ifndef FLEXPM_FMU2_H
#define FLEXPM_FMU2_H

#include "fmu_model.h"

/* FMI2_FUNCTION_PREFIX (FMI 2.0 section 2.1.1): defined, e.g. -DFMI2_FUNCTION_PREFIX=
 * HybridController_, every fmi2 function is named with that prefix, so that the sources of
 * several FMUs compile and link into one program. FMI 2.0's own header does that; some
 * copies of it (FMPy's) drop the prefix, so it is restored here. The default visibility
 * around the header: the fmi2 functions are exported under -fvisibility=hidden. */
FMU_EXPORTED_BEGIN
#include "fmi2Functions.h"
FMU_EXPORTED_END
#if defined(FMI2_FUNCTION_PREFIX)
#undef fmi2FullName
#define FMU2_PASTE(a, b) a##b
#define FMU2_PASTE2(a, b) FMU2_PASTE(a, b)
#define fmi2FullName(name) FMU2_PASTE2(FMI2_FUNCTION_PREFIX, name)
#endif

#endif
