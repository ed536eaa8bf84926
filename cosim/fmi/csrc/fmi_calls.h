/* The FMI 2.0 and FMI 3.0 functions the compiled loop calls by address.
 *
 * Only the prototypes it needs, written with plain C types so that no FMI header is
 * required: an fmi2Component / fmi3Instance is a void pointer, a value reference an
 * unsigned 32-bit integer, fmi2Boolean an int and fmi3Boolean a C bool, a status an int.
 */
#ifndef COSIM_FMI_CALLS_H
#define COSIM_FMI_CALLS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define COSIM_FMI_OK 0

/* Any function, as its address is handed over from Python; cast to its prototype
 * below before the call (a cast between function pointer types is ISO C). */
typedef void (*cosim_function)(void);

/* fmi2SetReal / fmi2GetReal */
typedef int (*cosim_fmi2_reals)(void *, const uint32_t *, size_t, double *);
/* fmi3SetFloat64 / fmi3GetFloat64 (the value count repeated) */
typedef int (*cosim_fmi3_float64s)(void *, const uint32_t *, size_t, double *, size_t);
/* fmi2DoStep(c, t, h, noSetFMUStatePriorToCurrentPoint) */
typedef int (*cosim_fmi2_do_step)(void *, double, double, int);
/* fmi3DoStep(inst, t, h, noSet, eventHandlingNeeded*, terminateSimulation*, earlyReturn*, lastSuccessfulTime*) */
typedef int (*cosim_fmi3_do_step)(void *, double, double, bool, bool *, bool *, bool *, double *);
/* fmi2SetTime / fmi3SetTime */
typedef int (*cosim_fmi_set_time)(void *, double);
/* fmi2SetContinuousStates / fmi2GetDerivatives and their FMI 3 namesakes */
typedef int (*cosim_fmi_states)(void *, double *, size_t);
/* fmi2CompletedIntegratorStep(c, noSet, enterEventMode*, terminateSimulation*) */
typedef int (*cosim_fmi2_completed_step)(void *, int, int *, int *);
/* fmi3CompletedIntegratorStep(inst, noSet, enterEventMode*, terminateSimulation*) */
typedef int (*cosim_fmi3_completed_step)(void *, bool, bool *, bool *);

#if defined(_WIN32)
#define COSIM_EXPORT __declspec(dllexport)
#else
#define COSIM_EXPORT __attribute__((visibility("default")))
#endif

#endif
