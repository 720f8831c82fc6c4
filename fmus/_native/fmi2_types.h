/*
 * fmi2_types.h -- FMI 2.0 platform types, status codes and callback structure.
 *
 * Written for dualcrane's native FMUs from the text of the FMI 2.0.x standard
 * (section 2.1.2 "Platform Dependent Definitions" and 2.1.3 "Status Returned by
 * Functions", 2.1.5 "Creation, Destruction and Logging of FMU Instances").  The
 * names, the enumerator order and the layout of fmi2CallbackFunctions are fixed by
 * the standard, so a binary built with this header is ABI compatible with every
 * FMI 2.0 importer.  Platform "default": double, int, int-as-boolean, char strings.
 */
#ifndef DUALCRANE_FMI2_TYPES_H
#define DUALCRANE_FMI2_TYPES_H

#include <stddef.h>

#define fmi2TypesPlatform "default"
#define fmi2Version "2.0"

typedef void *fmi2Component;            /* an FMU instance (opaque to the importer) */
typedef void *fmi2ComponentEnvironment; /* the importer's pointer, handed back to its logger */
typedef void *fmi2FMUstate;             /* a saved FMU state (opaque to the importer) */
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

#define fmi2True 1
#define fmi2False 0

typedef enum {
    fmi2OK,
    fmi2Warning,
    fmi2Discard,
    fmi2Error,
    fmi2Fatal,
    fmi2Pending
} fmi2Status;

typedef enum {
    fmi2ModelExchange,
    fmi2CoSimulation
} fmi2Type;

typedef enum {
    fmi2DoStepStatus,
    fmi2PendingStatus,
    fmi2LastSuccessfulTime,
    fmi2Terminated
} fmi2StatusKind;

/* the logger's message is a printf format; the variadic arguments fill it */
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment componentEnvironment, fmi2String instanceName,
                                   fmi2Status status, fmi2String category, fmi2String message, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t nobj, size_t size);
typedef void (*fmi2CallbackFreeMemory)(void *obj);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment componentEnvironment, fmi2Status status);

typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#endif /* DUALCRANE_FMI2_TYPES_H */
