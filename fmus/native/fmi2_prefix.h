/* The FMI 2.0 API under a prefix: nm2_fmi2Instantiate and so on, for the FMI 3.0
 * build (fmi3_model.c calls the FMI 2.0 wrapper, fmi2_model.c, through these names;
 * fmi2_prefixed.c compiles the wrapper with them).
 *
 * fmi2Functions.h's FMI2_FUNCTION_PREFIX would do this, but the copy FMPy ships
 * (the one the FMUs carry) defines fmi2FullName(name) as name whatever the prefix:
 * so the prefix is pasted here, after that header, and every FMI 2.0 function
 * name used below this point (fmi2Instantiate -> fmi2FullName(fmi2Instantiate))
 * gets it. The prototypes are declared again under the prefixed names, so both
 * files are checked against FMI 2.0's function types.
 */
#ifndef FMI2_PREFIX_H
#define FMI2_PREFIX_H

#include "fmi2Functions.h"

#ifndef FMI2_FUNCTION_PREFIX
#define FMI2_FUNCTION_PREFIX nm2_
#endif
#define fmi2PrefixPaste(a, b) a ## b
#define fmi2PrefixPasteB(a, b) fmi2PrefixPaste(a, b)
#undef fmi2FullName
#define fmi2FullName(name) fmi2PrefixPasteB(FMI2_FUNCTION_PREFIX, name)

fmi2SetDebugLoggingTYPE fmi2SetDebugLogging;
fmi2InstantiateTYPE fmi2Instantiate;
fmi2FreeInstanceTYPE fmi2FreeInstance;
fmi2SetupExperimentTYPE fmi2SetupExperiment;
fmi2EnterInitializationModeTYPE fmi2EnterInitializationMode;
fmi2ExitInitializationModeTYPE fmi2ExitInitializationMode;
fmi2TerminateTYPE fmi2Terminate;
fmi2ResetTYPE fmi2Reset;
fmi2GetRealTYPE fmi2GetReal;
fmi2GetIntegerTYPE fmi2GetInteger;
fmi2GetBooleanTYPE fmi2GetBoolean;
fmi2GetStringTYPE fmi2GetString;
fmi2SetRealTYPE fmi2SetReal;
fmi2SetIntegerTYPE fmi2SetInteger;
fmi2SetBooleanTYPE fmi2SetBoolean;
fmi2SetStringTYPE fmi2SetString;
fmi2DoStepTYPE fmi2DoStep;
fmi2GetFMUstateTYPE fmi2GetFMUstate;
fmi2SetFMUstateTYPE fmi2SetFMUstate;
fmi2FreeFMUstateTYPE fmi2FreeFMUstate;
fmi2SerializedFMUstateSizeTYPE fmi2SerializedFMUstateSize;
fmi2SerializeFMUstateTYPE fmi2SerializeFMUstate;
fmi2DeSerializeFMUstateTYPE fmi2DeSerializeFMUstate;

#endif
