/* FMI 2.0 / 3.0 co-simulation wrapper for the small test models of tests/runtime.
 *
 * A model (generated header "model.h" by fmu_factory.py) owns a flat array r[NR] of all its real
 * variables (FMI 2.0: value reference = slot; FMI 3.0: value reference = variable index, arrays
 * span VAR_SIZE[vr] slots from VAR_OFFSET[vr]) and a state x[NX]. It provides
 *   model_start(r)            start values
 *   model_init(r, x)          initial state from the parameters (at exit of initialization)
 *   model_outputs(r, x)       outputs from state and inputs (feed-through allowed)
 *   model_step(r, x, h, n)    advance the state over h (step number n); 0 = ok, else error
 * Outputs are computed lazily when read after an input was set or a step was taken.
 */
#include <stdlib.h>
#include <string.h>
#include "model.h"

typedef struct {
    double r[NR];
    double x[NX > 0 ? NX : 1];
    long steps;
    int dirty;
} Instance;

static void refresh(Instance *m) {
    if (m->dirty) {
        model_outputs(m->r, m->x);
        m->dirty = 0;
    }
}

static void reset_instance(Instance *m) {
    memset(m, 0, sizeof(*m));
    model_start(m->r);
    m->dirty = 1;
}

#if FMI_MAJOR == 2
#include "fmi2Functions.h"

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)name; (void)res; (void)cb; (void)vis; (void)log;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, MODEL_GUID) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (m) reset_instance(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) {
    (void)c; (void)td; (void)tol; (void)t0; (void)sd; (void)t1;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *m = c;
    model_init(m->r, m->x);
    m->dirty = 1;
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { reset_instance(c); return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c;
    refresh(m);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR) return fmi2Error;
        v[i] = m->r[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR) return fmi2Error;
        m->r[vr[i]] = v[i];
    }
    m->dirty = 1;
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *m = c;
    (void)t; (void)noSetPrior;
    refresh(m);
    if (model_step(m->r, m->x, h, m->steps) != 0) return fmi2Error;
    m->steps++;
    m->dirty = 1;
    return fmi2OK;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)c; (void)s; *v = fmi2OK;
    return fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)c; (void)s; *v = fmi2False;
    return fmi2OK;
}
#else
#include "fmi3Functions.h"

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi3OK;
}
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean vis,
                                         fmi3Boolean log, fmi3Boolean evt, fmi3Boolean early,
                                         const fmi3ValueReference req[], size_t nreq,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback logcb,
                                         fmi3IntermediateUpdateCallback upd) {
    (void)name; (void)res; (void)vis; (void)log; (void)evt; (void)early; (void)req; (void)nreq;
    (void)env; (void)logcb; (void)upd;
    if (!token || strcmp(token, MODEL_GUID) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (m) reset_instance(m);
    return m;
}
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean td, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean sd, fmi3Float64 t1) {
    (void)c; (void)td; (void)tol; (void)t0; (void)sd; (void)t1;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *m = c;
    model_init(m->r, m->x);
    m->dirty = 1;
    return fmi3OK;
}
fmi3Status fmi3EnterStepMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { reset_instance(c); return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    Instance *m = c;
    size_t k = 0;
    refresh(m);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= NVARS || k + VAR_SIZE[vr[i]] > nv) return fmi3Error;
        for (unsigned j = 0; j < VAR_SIZE[vr[i]]; j++) v[k++] = m->r[VAR_OFFSET[vr[i]] + j];
    }
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[],
                          size_t nv) {
    Instance *m = c;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= NVARS || k + VAR_SIZE[vr[i]] > nv) return fmi3Error;
        for (unsigned j = 0; j < VAR_SIZE[vr[i]]; j++) m->r[VAR_OFFSET[vr[i]] + j] = v[k++];
    }
    m->dirty = 1;
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventNeeded, fmi3Boolean *terminate, fmi3Boolean *early,
                      fmi3Float64 *lastTime) {
    Instance *m = c;
    (void)noSetPrior;
    *eventNeeded = fmi3False;
    *terminate = fmi3False;
    *early = fmi3False;
    *lastTime = t + h;
    refresh(m);
    if (model_step(m->r, m->x, h, m->steps) != 0) return fmi3Error;
    m->steps++;
    m->dirty = 1;
    return fmi3OK;
}
#endif
