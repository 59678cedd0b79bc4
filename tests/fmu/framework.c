/* The FMI 2.0 / 3.0 Model Exchange API over one model's callbacks, for the
   test FMUs. Build with -DFMI_VERSION=2 or 3, -DMODEL_FILE="models/x.c",
   -DMODEL_IDENTIFIER=x and -DTOKEN="{...}" (the GUID / instantiation token
   of its modelDescription.xml). Every variable is a Real (FMI 2) / Float64
   (FMI 3), its value reference the index into `v`. */

#include <stdlib.h>
#include <string.h>

typedef struct {
    int values_changed;
    int new_needed;
    int terminate;
    int next_defined;
    double next_time;
} Event;

#include MODEL_FILE

typedef struct {
    double v[NV];
    double t;
    int iteration;
} Instance;

static void reset(Instance *m) {
    memset(m->v, 0, sizeof m->v);
    start_values(m->v);
    m->t = 0.0;
    m->iteration = 0;
}

/* Value references from 1000 on are the event indicators (FMI 3 declares
   them as variables). */
#define INDICATOR_VR 1000
/* FMI 3's independent variable, time. */
#define TIME_VR 999

static int copy_out(Instance *m, const unsigned *vr, size_t n, double *value) {
    double z[NZ > 0 ? NZ : 1];
    calc(m->t, m->v);
    if (NZ > 0) indicators(m->t, m->v, z);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < NV) {
            value[i] = m->v[vr[i]];
        } else if (vr[i] == TIME_VR) {
            value[i] = m->t;
        } else if (vr[i] >= INDICATOR_VR && vr[i] < INDICATOR_VR + NZ) {
            value[i] = z[vr[i] - INDICATOR_VR];
        } else {
            return 0;
        }
    }
    return 1;
}

static int copy_in(Instance *m, const unsigned *vr, size_t n, const double *value) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NV) return 0;
        m->v[vr[i]] = value[i];
    }
    return 1;
}

static double nominal(size_t i) {
#ifdef HAS_NOMINALS
    return NOMINALS[i];
#else
    (void)i;
    return 1.0;
#endif
}

/* Whether the model has broken down (FAILS_FROM: its derivatives fail
   from that time on). */
static int fails(const Instance *m) {
#ifdef FAILS_FROM
    return m->t >= FAILS_FROM;
#else
    (void)m;
    return 0;
#endif
}

static Event update(Instance *m) {
    Event e = {0, 0, 0, 0, 0.0};
    event_update(m->t, m->v, &m->iteration, &e);
    m->iteration++;
    return e;
}

#ifdef HAS_JACOBIAN
/* sum_k d(unknown_i)/d(known_k) seed_k. */
static void directional(Instance *m, const unsigned *unknown, size_t nu, const unsigned *known, size_t nk,
                        const double *seed, double *out) {
    for (size_t i = 0; i < nu; i++) {
        out[i] = 0.0;
        for (size_t k = 0; k < nk; k++) out[i] += jacobian_entry(m->v, unknown[i], known[k]) * seed[k];
    }
}
#endif

#if FMI_VERSION == 2
#include "fmi2Functions.h"

#ifdef HAS_JACOBIAN
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk, const fmi2Real seed[],
                                        fmi2Real out[]) {
    directional(c, u, nu, k, nk, seed, out);
    return fmi2OK;
}
#endif

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    (void)name; (void)resources; (void)visible; (void)logging;
    if (type != fmi2ModelExchange || !functions || !functions->logger || !guid || strcmp(guid, TOKEN) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (m) reset(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    ((Instance *)c)->t = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { ((Instance *)c)->iteration = 0; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { reset(c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    return copy_out(c, vr, n, value) ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    return copy_in(c, vr, n, value) ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) { ((Instance *)c)->iteration = 0; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Event e = update(c);
    info->newDiscreteStatesNeeded = e.new_needed;
    info->terminateSimulation = e.terminate;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = e.values_changed;
    info->nextEventTimeDefined = e.next_defined;
    info->nextEventTime = e.next_time;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set, fmi2Boolean *enter, fmi2Boolean *stop) {
    (void)c; (void)no_set;
    *enter = fmi2False;
    *stop = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Instance *)c)->t = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    if (nx != NX) return fmi2Error;
    return copy_in(c, STATES, nx, x) ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    if (nx != NX || fails((Instance *)c)) return fmi2Error;
    return copy_out(c, DERS, nx, dx) ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    Instance *m = c;
    if (nz != NZ) return fmi2Error;
    if (NZ > 0) indicators(m->t, m->v, z);
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    if (nx != NX) return fmi2Error;
    return copy_out(c, STATES, nx, x) ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)c;
    for (size_t i = 0; i < nx; i++) x[i] = nominal(i);
    return fmi2OK;
}

#else
#include "fmi3Functions.h"

#ifdef HAS_JACOBIAN
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[],
                                        size_t nseed, fmi3Float64 out[], size_t nout) {
    if (nseed != nk || nout != nu) return fmi3Error;
    directional(c, u, nu, k, nk, seed, out);
    return fmi3OK;
}
#endif

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi3OK;
}
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                          fmi3Boolean logging, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    (void)name; (void)resources; (void)visible; (void)logging; (void)env; (void)log;
    if (!token || strcmp(token, TOKEN) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (m) reset(m);
    return m;
}
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tol_defined, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stop_defined, fmi3Float64 stop) {
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    ((Instance *)c)->t = start;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { ((Instance *)c)->iteration = 0; return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { ((Instance *)c)->iteration = 0; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { reset(c); return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 values[], size_t nv) {
    if (nv != n) return fmi3Error;
    return copy_out(c, vr, n, values) ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 values[], size_t nv) {
    if (nv != n) return fmi3Error;
    return copy_in(c, vr, n, values) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needed, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals_changed, fmi3Boolean *values_changed,
                                    fmi3Boolean *next_defined, fmi3Float64 *next_time) {
    Event e = update(c);
    *needed = e.new_needed;
    *terminate = e.terminate;
    *nominals_changed = fmi3False;
    *values_changed = e.values_changed;
    *next_defined = e.next_defined;
    *next_time = e.next_time;
    return fmi3OK;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean no_set, fmi3Boolean *enter, fmi3Boolean *stop) {
    (void)c; (void)no_set;
    *enter = fmi3False;
    *stop = fmi3False;
    return fmi3OK;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { ((Instance *)c)->t = t; return fmi3OK; }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    if (nx != NX) return fmi3Error;
    return copy_in(c, STATES, nx, x) ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
    if (nx != NX || fails((Instance *)c)) return fmi3Error;
    return copy_out(c, DERS, nx, dx) ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) {
    Instance *m = c;
    if (nz != NZ) return fmi3Error;
    if (NZ > 0) indicators(m->t, m->v, z);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    if (nx != NX) return fmi3Error;
    return copy_out(c, STATES, nx, x) ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    (void)c;
    for (size_t i = 0; i < nx; i++) x[i] = nominal(i);
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { (void)c; *n = NZ; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = NX; return fmi3OK; }
#endif
