/* zg_instance.c - the FMU instance shared by the FMI 2.0 and FMI 3.0 layers (zerog-fmu).
 *
 * Semantics (fixed step h, step index k, t = k h):
 *     y_k = output(x_k, u_k, p, k)       computed on get, from the current values (feed-through)
 *     x_{k+1} = update(x_k, u_k, p, k)   one model step; a communication step is n of them
 *     x_0 = initial(p)                   at the end of initialization
 *
 * The model's C has initial, output, update and output_update: output and update in one function,
 * whose common subexpressions are computed once (a plant's output and the first stage of its
 * integrator are the same mechanics). While the importer reads the outputs and then steps with the
 * values it read (set, get, doStep), get computes both and doStep takes the next state computed
 * there. A next state thrown away unused (an input or parameter changed between get and doStep:
 * the runtime's order for an FMU without feed-through, get, set, doStep, and fmpy's, set,
 * doStep, get) stops that: get then computes the outputs alone and doStep the next state alone,
 * until a doStep finds the outputs read for its very values again. Either way every result is the
 * one of output and update, bit for bit.
 *
 * A refused value (not finite, out of bounds) returns ZG_DISCARD and changes nothing; any other
 * refused call (wrong mode, unknown value reference, NULL pointer, wrong size, fixed parameter
 * after initialization, a step the FMU cannot take) returns ZG_ERROR, changes nothing but the
 * mode (the standard's error state) and logs why. Messages of status discard and error are
 * delivered even when debug logging is off (unless the importer switched their category off), so
 * an importer always learns why a call failed. Every conversion of a time or a step count to an
 * integer is range-checked first (ZG_MAX_STEP_INDEX, ZG_MAX_STEPS_PER_CALL).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "zg_instance.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

#define ZG_MAGIC 0x7a674655u /* "zgFU" */
#define ZG_SNAPSHOT_MAGIC 0x7a675354u
#define ZG_MAX_DIMS 8
#define ZG_MESSAGE_SIZE 1024
#define ZG_NAME_SIZE 256

const char *const zg_category_names[ZG_NCATEGORIES] = {"logEvents", "logStatusWarning", "logStatusDiscard",
                                                       "logStatusError", "logAll"};

struct zg_snapshot {
    unsigned int magic;
    const zg_model *model;
    int mode;
    int x_valid;
    int stop_defined;
    long long k;
    long long k_start;
    double stop_time;
    double data[]; /* x, u, p */
};

/* ---- logging ------------------------------------------------------------------------------ */

static void zg_vlog(zg_instance *inst, zg_status status, int category, const char *fmt, va_list ap) {
    char message[ZG_MESSAGE_SIZE];
    if (!inst || !inst->sink || !inst->category_on[category]) return;
    if (!inst->logging_on && status < ZG_DISCARD) return;
    vsnprintf(message, sizeof message, fmt, ap);
    message[sizeof message - 1] = '\0';
    inst->sink(inst, status, zg_category_names[category], message);
}

void zg_log(zg_instance *inst, zg_status status, int category, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    zg_vlog(inst, status, category, fmt, ap);
    va_end(ap);
}

zg_status zg_error(zg_instance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    zg_vlog(inst, ZG_ERROR, ZG_LOG_ERROR, fmt, ap);
    va_end(ap);
    inst->mode = inst->fmi_version == 2 ? ZG_ERROR_STATE : ZG_TERMINATED;
    return ZG_ERROR;
}

zg_status zg_discard(zg_instance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    zg_vlog(inst, ZG_DISCARD, ZG_LOG_DISCARD, fmt, ap);
    va_end(ap);
    return ZG_DISCARD;
}

const char *zg_mode_name(int mode) {
    switch (mode) {
    case ZG_INSTANTIATED: return "the instantiated state";
    case ZG_INITIALIZATION: return "initialization mode";
    case ZG_STEP: return "step mode";
    case ZG_EVENT: return "event mode";
    case ZG_TERMINATED: return "the terminated state";
    case ZG_ERROR_STATE: return "the error state (a call returned fmi2Error; reset or restore an FMU state)";
    default: return "an unknown state";
    }
}

int zg_allowed(zg_instance *inst, const char *fn, int modes) {
    if (inst->mode & modes) return 1;
    zg_error(inst, "%s: not allowed in %s", fn, zg_mode_name(inst->mode));
    return 0;
}

/* A number as text with ``digits`` significant digits, the same on every C library (non-finite
 * values differ otherwise). */
static const char *zg_digits(double v, int digits, char *buf, size_t n) {
    if (isnan(v)) return "nan";
    if (isinf(v)) return v > 0 ? "inf" : "-inf";
    snprintf(buf, n, "%.*g", digits, v);
    return buf;
}

/* As %g: the form of the bounds in messages, the same as the Python side's (Variable.check). */
static const char *zg_number(double v, char *buf, size_t n) {
    return zg_digits(v, 6, buf, n);
}

/* The FMI 2.0 name of element e of v: name, or name[i] / name[i,j] (1-based, row-major). */
static const char *zg_element_name(const zg_variable *v, int e, char *buf, size_t n) {
    int idx[ZG_MAX_DIMS];
    int d, rem = e;
    size_t len;
    if (v->ndims == 0 || v->ndims > ZG_MAX_DIMS) return v->name;
    for (d = v->ndims - 1; d >= 0; --d) {
        idx[d] = rem % v->dims[d];
        rem /= v->dims[d];
    }
    len = (size_t)snprintf(buf, n, "%s[", v->name);
    for (d = 0; d < v->ndims && len < n; ++d) len += (size_t)snprintf(buf + len, n - len, d ? ",%d" : "%d", idx[d] + 1);
    if (len < n) snprintf(buf + len, n - len, "]");
    return buf;
}

/* ---- instantiation ------------------------------------------------------------------------ */

/* The state, an input, a parameter or the time changed: the outputs no longer hold, nor the next
 * state computed with them; one computed and never taken stops the prediction. */
static void zg_values_changed(zg_instance *inst) {
    if (inst->xn_valid) inst->predict = 0;
    inst->y_valid = inst->xn_valid = 0;
}

static void zg_load_defaults(zg_instance *inst) {
    const zg_model *m = inst->model;
    int i, e;
    for (i = 0; i < m->nvars; ++i) {
        const zg_variable *v = &m->vars[i];
        double *dst = v->causality == ZG_INPUT ? inst->u : v->causality == ZG_PARAMETER ? inst->p : NULL;
        if (!dst || !v->start) continue;
        for (e = 0; e < v->size; ++e) dst[v->offset + e] = v->start[e];
    }
    memset(inst->x, 0, sizeof(double) * (size_t)(m->nx > 0 ? m->nx : 1));
    inst->mode = ZG_INSTANTIATED;
    inst->k = inst->k_start = 0;
    inst->stop_defined = 0;
    inst->stop_time = 0.0;
    inst->x_valid = 0;
    zg_values_changed(inst);
    inst->predict = 1;
}

static void *zg_array(zg_instance *inst, zg_int n, size_t size) {
    return inst->alloc((size_t)(n > 0 ? n : 1), size);
}

static void zg_release_buffers(zg_instance *inst) {
    void *buffers[11];
    int i;
    buffers[0] = inst->name;
    buffers[1] = inst->x;
    buffers[2] = inst->x_next;
    buffers[3] = inst->u;
    buffers[4] = inst->p;
    buffers[5] = inst->y;
    buffers[6] = (void *)inst->arg;
    buffers[7] = inst->res;
    buffers[8] = inst->iw;
    buffers[9] = inst->w;
    buffers[10] = inst->vr_index;
    for (i = 0; i < 11; ++i)
        if (buffers[i]) inst->dealloc(buffers[i]);
}

zg_instance *zg_new(const zg_model *model, int fmi_version, const char *name, int logging_on, zg_sink sink,
                    void *importer_env, void (*importer_logger)(void), zg_calloc alloc, zg_dealloc dealloc) {
    const zg_function *fns = model->functions;
    zg_int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
    zg_instance *inst;
    int i;
    if (!alloc || !dealloc) {
        alloc = calloc;
        dealloc = free;
    }
    inst = (zg_instance *)alloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->magic = ZG_MAGIC;
    inst->model = model;
    inst->fmi_version = fmi_version;
    inst->logging_on = logging_on;
    for (i = 0; i < ZG_NCATEGORIES; ++i) inst->category_on[i] = 1;
    inst->sink = sink;
    inst->importer_env = importer_env;
    inst->importer_logger = importer_logger;
    inst->alloc = alloc;
    inst->dealloc = dealloc;
    for (i = 0; i < ZG_NFUNCTIONS; ++i) {
        zg_int a = 0, r = 0, iw = 0, w = 0;
        fns[i].work(&a, &r, &iw, &w);
        if (a > sz_arg) sz_arg = a;
        if (r > sz_res) sz_res = r;
        if (iw > sz_iw) sz_iw = iw;
        if (w > sz_w) sz_w = w;
    }
    inst->name = (char *)alloc(strlen(name) + 1, 1);
    inst->x = (double *)zg_array(inst, model->nx, sizeof(double));
    inst->x_next = (double *)zg_array(inst, model->nx, sizeof(double));
    inst->u = (double *)zg_array(inst, model->nu, sizeof(double));
    inst->p = (double *)zg_array(inst, model->np, sizeof(double));
    inst->y = (double *)zg_array(inst, model->ny, sizeof(double));
    inst->arg = (const double **)zg_array(inst, sz_arg, sizeof(double *));
    inst->res = (double **)zg_array(inst, sz_res, sizeof(double *));
    inst->iw = (zg_int *)zg_array(inst, sz_iw, sizeof(zg_int));
    inst->w = (double *)zg_array(inst, sz_w, sizeof(double));
    if (model->nvars > 0) {
        const zg_variable *last = &model->vars[model->nvars - 1];
        inst->vr_count = last->vr + (unsigned int)last->size;
    }
    inst->vr_index = (int *)zg_array(inst, (zg_int)inst->vr_count, sizeof(int));
    if (!inst->name || !inst->x || !inst->x_next || !inst->u || !inst->p || !inst->y || !inst->arg || !inst->res ||
        !inst->iw || !inst->w || !inst->vr_index) {
        zg_error(inst, "instantiate: out of memory");
        zg_release_buffers(inst);
        dealloc(inst);
        return NULL;
    }
    strcpy(inst->name, name);
    {
        unsigned int r;
        int v, e;
        for (r = 0; r < inst->vr_count; ++r) inst->vr_index[r] = -1;
        for (v = 0; v < model->nvars; ++v)
            for (e = 0; e < model->vars[v].size; ++e) inst->vr_index[model->vars[v].vr + (unsigned int)e] = v;
    }
    for (i = 0; i < ZG_NFUNCTIONS; ++i) {
        fns[i].incref();
        inst->mem[i] = fns[i].checkout();
    }
    zg_load_defaults(inst);
    return inst;
}

void zg_free(zg_instance *inst) {
    const zg_function *fns = inst->model->functions;
    zg_dealloc dealloc = inst->dealloc;
    int i;
    for (i = 0; i < ZG_NFUNCTIONS; ++i) {
        fns[i].release(inst->mem[i]);
        fns[i].decref();
    }
    zg_release_buffers(inst);
    inst->magic = 0;
    dealloc(inst);
}

zg_instance *zg_checked(void *handle) {
    zg_instance *inst = (zg_instance *)handle;
    if (!inst || inst->magic != ZG_MAGIC) return NULL;
    return inst;
}

int zg_valid_name(const char *name) {
    if (!name) return 0;
    for (; *name; ++name)
        if (*name != ' ' && *name != '\t' && *name != '\n' && *name != '\r' && *name != '\v' && *name != '\f')
            return 1;
    return 0;
}

zg_status zg_set_logging(zg_instance *inst, const char *fn, int on, size_t n, const char *const categories[]) {
    size_t i;
    int c;
    if (n == 0) {
        inst->logging_on = on;
        for (c = 0; c < ZG_NCATEGORIES; ++c) inst->category_on[c] = on || c == ZG_LOG_ERROR || c == ZG_LOG_DISCARD;
        return ZG_OK;
    }
    if (!categories) return zg_error(inst, "%s: the array of categories is NULL", fn);
    for (i = 0; i < n; ++i) {
        for (c = 0; c < ZG_NCATEGORIES; ++c)
            if (categories[i] && strcmp(categories[i], zg_category_names[c]) == 0) break;
        if (c == ZG_NCATEGORIES)
            return zg_error(inst, "%s: unknown log category \"%s\"; this FMU has logEvents, logStatusWarning, "
                                  "logStatusDiscard, logStatusError and logAll", fn,
                            categories[i] ? categories[i] : "(NULL)");
    }
    for (i = 0; i < n; ++i)
        for (c = 0; c < ZG_NCATEGORIES; ++c)
            if (strcmp(categories[i], zg_category_names[c]) == 0) {
                int all = c == ZG_LOG_ALL, d;
                for (d = 0; d < ZG_NCATEGORIES; ++d)
                    if (all || d == c) inst->category_on[d] = on;
            }
    if (on) inst->logging_on = 1;
    return ZG_OK;
}

/* ---- evaluation --------------------------------------------------------------------------- */

/* One generated function: initial -> x0 into result; output -> y into result; update -> x_next
 * into result; output_update -> y into result and x_next into next. */
static int zg_eval(zg_instance *inst, int which, double *result, double *next) {
    const zg_function *f = &inst->model->functions[which];
    double k = (double)inst->k; /* exact: |k| <= ZG_MAX_STEP_INDEX < 2^53 */
    if (which == ZG_F_INITIAL) {
        inst->arg[0] = inst->p;
    } else {
        inst->arg[0] = inst->x;
        inst->arg[1] = inst->u;
        inst->arg[2] = inst->p;
        inst->arg[3] = &k;
    }
    inst->res[0] = result;
    inst->res[1] = which == ZG_F_OUTPUT_UPDATE ? next : NULL; /* res has room: output_update has 2 */
    return f->eval(inst->arg, inst->res, inst->iw, inst->w, inst->mem[which]);
}

/* Index of the first non-finite value of v[0..n-1], or -1. */
static int zg_first_nonfinite(const double *v, int n) {
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return i;
    return -1;
}

static zg_status zg_nonfinite_state(zg_instance *inst, const char *fn, const double *x, int i, const char *what) {
    char num[32];
    return zg_error(inst, "%s: %s %s became %s at step %.0f", fn, what, inst->model->state_names[i],
                    zg_number(x[i], num, sizeof num), (double)inst->k);
}

/* x = initial(p), when p changed since it was last computed (before the end of initialization). */
static zg_status zg_ensure_initial_state(zg_instance *inst, const char *fn) {
    int bad;
    if (inst->x_valid) return ZG_OK;
    if (zg_eval(inst, ZG_F_INITIAL, inst->x, NULL)) return zg_error(inst, "%s: the model's initial function failed", fn);
    bad = zg_first_nonfinite(inst->x, inst->model->nx);
    if (bad >= 0) return zg_nonfinite_state(inst, fn, inst->x, bad, "the initial state");
    inst->x_valid = 1;
    zg_values_changed(inst);
    return ZG_OK;
}

/* y = output(x, u, p, k) for the current values; in step mode, while predicting, also
 * x_next = update(x, u, p, k) (see the file's comment). */
static zg_status zg_ensure_outputs(zg_instance *inst, const char *fn) {
    const zg_model *m = inst->model;
    char name[ZG_NAME_SIZE], num[32];
    int i, e, predict = inst->predict && inst->mode == ZG_STEP;
    if (inst->y_valid) return ZG_OK;
    if (!inst->x_valid && zg_ensure_initial_state(inst, fn) != ZG_OK) return ZG_ERROR; /* before the end of init. */
    if (zg_eval(inst, predict ? ZG_F_OUTPUT_UPDATE : ZG_F_OUTPUT, inst->y, inst->x_next))
        return zg_error(inst, "%s: the model's output function failed at step %.0f", fn, (double)inst->k);
    for (i = 0; i < m->nvars; ++i) {
        const zg_variable *v = &m->vars[i];
        if (v->causality != ZG_OUTPUT) continue;
        e = zg_first_nonfinite(inst->y + v->offset, v->size);
        if (e >= 0)
            return zg_error(inst, "%s: output %s = %s is not finite at step %.0f", fn,
                            zg_element_name(v, e, name, sizeof name),
                            zg_number(inst->y[v->offset + e], num, sizeof num), (double)inst->k);
    }
    inst->y_valid = 1;
    inst->xn_valid = predict;
    return ZG_OK;
}

/* ---- time and mode changes ---------------------------------------------------------------- */

double zg_time(const zg_instance *inst) {
    return (double)inst->k * inst->model->step;
}

static int zg_close(double a, double b, double h, double tolerance) {
    return fabs(a - b) <= tolerance * h;
}

/* The time range of the FMU, for messages: ZG_MAX_STEP_INDEX model steps. */
static double zg_time_range(const zg_instance *inst) {
    return (double)ZG_MAX_STEP_INDEX * inst->model->step;
}

zg_status zg_set_experiment(zg_instance *inst, const char *fn, double start_time, int stop_defined,
                            double stop_time) {
    double h = inst->model->step, steps, n;
    char num[32], lim[32];
    if (!isfinite(start_time))
        return zg_error(inst, "%s: startTime must be finite, got %s", fn, zg_number(start_time, num, sizeof num));
    steps = start_time / h;
    if (!(fabs(steps) <= (double)ZG_MAX_STEP_INDEX))
        return zg_error(inst, "%s: startTime %s s is outside the FMU's time range of -%s .. %s s (2^42 model steps of %g s)",
                        fn, zg_number(start_time, num, sizeof num), zg_number(zg_time_range(inst), lim, sizeof lim),
                        lim, h);
    n = floor(steps + 0.5);
    if (!zg_close(start_time, n * h, h, ZG_STEP_TOLERANCE))
        return zg_error(inst, "%s: startTime %.17g is not a whole number of model steps of %g s", fn, start_time, h);
    if (stop_defined && !isfinite(stop_time))
        return zg_error(inst, "%s: stopTime must be finite when stopTimeDefined is true, got %s", fn,
                        zg_number(stop_time, num, sizeof num));
    if (stop_defined && stop_time < start_time)
        return zg_error(inst, "%s: stopTime %.17g is before startTime %.17g", fn, stop_time, start_time);
    inst->k_start = inst->k = (long long)n;
    inst->stop_defined = stop_defined ? 1 : 0;
    inst->stop_time = stop_defined ? stop_time : 0.0;
    return ZG_OK;
}

zg_status zg_enter_initialization(zg_instance *inst, const char *fn) {
    if (!zg_allowed(inst, fn, ZG_INSTANTIATED)) return ZG_ERROR;
    inst->mode = ZG_INITIALIZATION;
    inst->k = inst->k_start;
    inst->x_valid = 0;
    zg_values_changed(inst);
    zg_log(inst, ZG_OK, ZG_LOG_EVENTS, "%s: initialization mode at t = %g", fn, zg_time(inst));
    return ZG_OK;
}

zg_status zg_exit_initialization(zg_instance *inst, const char *fn) {
    if (!zg_allowed(inst, fn, ZG_INITIALIZATION)) return ZG_ERROR;
    if (zg_ensure_initial_state(inst, fn) != ZG_OK) return ZG_ERROR;
    inst->mode = inst->event_mode_used ? ZG_EVENT : ZG_STEP;
    zg_values_changed(inst);
    zg_log(inst, ZG_OK, ZG_LOG_EVENTS, "%s: %s at t = %g", fn, zg_mode_name(inst->mode), zg_time(inst));
    return ZG_OK;
}

zg_status zg_terminate(zg_instance *inst, const char *fn, int modes) {
    if (!zg_allowed(inst, fn, modes)) return ZG_ERROR;
    inst->mode = ZG_TERMINATED;
    zg_log(inst, ZG_OK, ZG_LOG_EVENTS, "%s: terminated at t = %g", fn, zg_time(inst));
    return ZG_OK;
}

zg_status zg_reset(zg_instance *inst, const char *fn) {
    zg_load_defaults(inst);
    zg_log(inst, ZG_OK, ZG_LOG_EVENTS, "%s: back to the instantiated state with default values", fn);
    return ZG_OK;
}

/* ---- getting and setting values ----------------------------------------------------------- */

typedef struct {
    const zg_variable *var;
    int first; /* first element addressed */
    int count; /* number of elements addressed */
} zg_ref;

/* The variable whose value references include vr, or NULL (a direct table lookup). */
static const zg_variable *zg_containing(const zg_instance *inst, unsigned int vr) {
    int v = vr < inst->vr_count ? inst->vr_index[vr] : -1;
    return v < 0 ? NULL : &inst->model->vars[v];
}

const zg_variable *zg_variable_of(const zg_instance *inst, unsigned int vr) {
    const zg_variable *v = zg_containing(inst, vr);
    if (v && inst->fmi_version == 3 && v->vr != vr) return NULL;
    return v;
}

const zg_dependency *zg_dependencies_of(const zg_instance *inst, unsigned int output_vr) {
    int i;
    for (i = 0; i < inst->model->ndeps; ++i)
        if (inst->model->deps[i].output_vr == output_vr) return &inst->model->deps[i];
    return NULL;
}

/* What vr addresses, without a word when it addresses nothing (the fast path of the getters). */
static inline int zg_lookup(const zg_instance *inst, unsigned int vr, zg_ref *ref) {
    int index = vr < inst->vr_count ? inst->vr_index[vr] : -1;
    const zg_variable *v;
    if (index < 0) return 0;
    v = &inst->model->vars[index];
    ref->var = v;
    if (inst->fmi_version == 2) {
        ref->first = (int)(vr - v->vr);
        ref->count = 1;
        return 1;
    }
    ref->first = 0;
    ref->count = v->size;
    return vr == v->vr;
}

/* What vr addresses; 0 after logging why it addresses nothing. */
static int zg_resolve(zg_instance *inst, const char *fn, unsigned int vr, zg_ref *ref) {
    const zg_variable *v;
    if (zg_lookup(inst, vr, ref)) return 1;
    v = zg_containing(inst, vr);
    if (!v)
        zg_error(inst, "%s: unknown value reference %u", fn, vr);
    else
        zg_error(inst, "%s: unknown value reference %u (the array %s has value reference %u)", fn, vr, v->name, v->vr);
    return 0;
}

static double *zg_storage(zg_instance *inst, const zg_variable *v) {
    switch (v->causality) {
    case ZG_INPUT: return inst->u + v->offset;
    case ZG_OUTPUT: return inst->y + v->offset;
    case ZG_PARAMETER: return inst->p + v->offset;
    default: return NULL;
    }
}

/* The name of what ref addresses: an element (FMI 2.0) or the whole variable (FMI 3.0). */
static const char *zg_ref_name(const zg_instance *inst, const zg_ref *ref, char *buf, size_t n) {
    return inst->fmi_version == 2 ? zg_element_name(ref->var, ref->first, buf, n) : ref->var->name;
}

static int zg_check_pointers(zg_instance *inst, const char *fn, size_t nvr, const void *vrs, const void *values) {
    if (nvr == 0) return 1;
    if (!vrs) {
        zg_error(inst, "%s: the array of value references is NULL", fn);
        return 0;
    }
    if (!values) {
        zg_error(inst, "%s: the array of values is NULL", fn);
        return 0;
    }
    return 1;
}

/* FMI 3.0: nValues differs from the number of values the references hold; logs both (or the
 * unknown reference found while counting) and returns ZG_ERROR. */
static zg_status zg_count_mismatch(zg_instance *inst, const char *fn, const unsigned int vrs[], size_t nvr,
                                   size_t nvalues) {
    size_t i, total = 0;
    zg_ref ref;
    for (i = 0; i < nvr; ++i) {
        if (!zg_resolve(inst, fn, vrs[i], &ref)) return ZG_ERROR;
        total += (size_t)ref.count;
    }
    return zg_error(inst, "%s: nValues is %lu, but the value references hold %lu values", fn, (unsigned long)nvalues,
                    (unsigned long)total);
}

zg_status zg_get_float64(zg_instance *inst, const char *fn, int modes, const unsigned int vrs[], size_t nvr,
                         double values[], size_t nvalues) {
    char name[ZG_NAME_SIZE];
    size_t i, j = 0;
    zg_ref ref;
    int e;
    if (!zg_allowed(inst, fn, modes)) return ZG_ERROR;
    if (!zg_check_pointers(inst, fn, nvr, vrs, values)) return ZG_ERROR;
    for (i = 0; i < nvr; ++i) {
        const double *src;
        if (!zg_lookup(inst, vrs[i], &ref) && !zg_resolve(inst, fn, vrs[i], &ref)) return ZG_ERROR;
        if (j + (size_t)ref.count > nvalues) return zg_count_mismatch(inst, fn, vrs, nvr, nvalues);
        if (inst->mode == ZG_INSTANTIATED && (ref.var->causality == ZG_OUTPUT || ref.var->causality == ZG_INDEPENDENT))
            return zg_error(inst, "%s: %s has no start value; its value is defined from initialization mode on", fn,
                            zg_ref_name(inst, &ref, name, sizeof name));
        if (ref.var->causality == ZG_INDEPENDENT) {
            values[j++] = zg_time(inst);
            continue;
        }
        if (ref.var->causality == ZG_OUTPUT && !inst->y_valid && zg_ensure_outputs(inst, fn) != ZG_OK) return ZG_ERROR;
        src = zg_storage(inst, ref.var) + ref.first;
        for (e = 0; e < ref.count; ++e) values[j++] = src[e];
    }
    if (j != nvalues) return zg_count_mismatch(inst, fn, vrs, nvr, nvalues);
    return ZG_OK;
}

/* Why the variable of ref may not be set now, logged (an error); 1 when it may. */
static int zg_settable(zg_instance *inst, const char *fn, const zg_ref *ref) {
    const zg_variable *v = ref->var;
    char buf[ZG_NAME_SIZE];
    if (v->causality == ZG_INDEPENDENT) {
        zg_error(inst, "%s: %s is the independent variable; it cannot be set", fn, zg_ref_name(inst, ref, buf, sizeof buf));
        return 0;
    }
    if (v->causality == ZG_OUTPUT) {
        zg_error(inst, "%s: %s is an output; it cannot be set", fn, zg_ref_name(inst, ref, buf, sizeof buf));
        return 0;
    }
    if (v->causality == ZG_PARAMETER && v->variability == ZG_FIXED && (inst->mode & (ZG_STEP | ZG_EVENT))) {
        zg_error(inst, "%s: %s is a fixed parameter; it can be set only before the end of initialization", fn,
                 zg_ref_name(inst, ref, buf, sizeof buf));
        return 0;
    }
    return 1;
}

/* Why value may not be element e of v, logged (a discard); 1 when it may (finite, within the bounds). */
static int zg_acceptable(zg_instance *inst, const char *fn, const zg_variable *v, int e, double value) {
    char name[ZG_NAME_SIZE], num[32], lim[32];
    if (!isfinite(value)) {
        zg_discard(inst, "%s: %s must be finite, got %s", fn, zg_element_name(v, e, name, sizeof name),
                   zg_number(value, num, sizeof num));
        return 0;
    }
    if (v->min && value < v->min[e]) {
        zg_discard(inst, "%s: %s = %s is below its minimum %s", fn, zg_element_name(v, e, name, sizeof name),
                   zg_number(value, num, sizeof num), zg_number(v->min[e], lim, sizeof lim));
        return 0;
    }
    if (v->max && value > v->max[e]) {
        zg_discard(inst, "%s: %s = %s is above its maximum %s", fn, zg_element_name(v, e, name, sizeof name),
                   zg_number(value, num, sizeof num), zg_number(v->max[e], lim, sizeof lim));
        return 0;
    }
    return 1;
}

zg_status zg_set_float64(zg_instance *inst, const char *fn, int modes, const unsigned int vrs[], size_t nvr,
                         const double values[], size_t nvalues) {
    int e, changed = 0;
    size_t i, j;
    zg_ref ref;
    if (!zg_allowed(inst, fn, modes)) return ZG_ERROR;
    if (!zg_check_pointers(inst, fn, nvr, vrs, values)) return ZG_ERROR;
    /* the references first (an error), then the values (a discard): a refused call changes nothing */
    for (i = 0, j = 0; i < nvr; ++i) {
        if (!zg_resolve(inst, fn, vrs[i], &ref)) return ZG_ERROR;
        if (!zg_settable(inst, fn, &ref)) return ZG_ERROR;
        j += (size_t)ref.count;
        if (j > nvalues) return zg_count_mismatch(inst, fn, vrs, nvr, nvalues);
    }
    if (j != nvalues) return zg_count_mismatch(inst, fn, vrs, nvr, nvalues);
    for (i = 0, j = 0; i < nvr; ++i) {
        zg_lookup(inst, vrs[i], &ref);
        for (e = 0; e < ref.count; ++e)
            if (!zg_acceptable(inst, fn, ref.var, ref.first + e, values[j + (size_t)e])) return ZG_DISCARD;
        j += (size_t)ref.count;
    }
    for (i = 0, j = 0; i < nvr; ++i) {
        double *dst;
        zg_lookup(inst, vrs[i], &ref);
        dst = zg_storage(inst, ref.var) + ref.first;
        /* an unchanged value (bit for bit) keeps the outputs computed for it */
        if (memcmp(dst, values + j, sizeof(double) * (size_t)ref.count) != 0) {
            memcpy(dst, values + j, sizeof(double) * (size_t)ref.count);
            changed = 1;
            if (ref.var->causality == ZG_PARAMETER && (inst->mode & (ZG_INSTANTIATED | ZG_INITIALIZATION)))
                inst->x_valid = 0;
        }
        j += (size_t)ref.count;
    }
    if (changed) zg_values_changed(inst);
    return ZG_OK;
}

zg_status zg_no_variables(zg_instance *inst, const char *fn, const char *type, const unsigned int vrs[], size_t nvr,
                          int modes) {
    const zg_variable *v;
    if (!zg_allowed(inst, fn, modes)) return ZG_ERROR;
    if (nvr == 0) return ZG_OK;
    if (!vrs) return zg_error(inst, "%s: the array of value references is NULL", fn);
    v = zg_containing(inst, vrs[0]);
    if (v)
        return zg_error(inst, "%s: value reference %u (%s) is a %s variable, not %s", fn, vrs[0], v->name,
                        inst->fmi_version == 2 ? "Real" : "Float64", type);
    return zg_error(inst, "%s: unknown value reference %u (this FMU has no %s variables)", fn, vrs[0], type);
}

zg_status zg_unsupported(zg_instance *inst, const char *fn, int modes, const char *why) {
    if (!zg_allowed(inst, fn, modes)) return ZG_ERROR;
    return zg_error(inst, "%s: not supported: %s", fn, why);
}

/* ---- stepping ----------------------------------------------------------------------------- */

zg_status zg_do_step(zg_instance *inst, const char *fn, double t, double h_comm, double *t_reached) {
    const zg_model *m = inst->model;
    double h = m->step, now = zg_time(inst), steps, n, end;
    char num[32], lim[32];
    long long i, count;
    int bad;
    if (t_reached) *t_reached = now;
    if (!zg_allowed(inst, fn, ZG_STEP)) return ZG_ERROR;
    if (!isfinite(h_comm) || h_comm <= 0)
        return zg_error(inst, "%s: communicationStepSize must be positive, got %s", fn,
                        zg_number(h_comm, num, sizeof num));
    steps = h_comm / h;
    if (!(steps <= (double)ZG_MAX_STEPS_PER_CALL + 0.5))
        return zg_error(inst, "%s: communicationStepSize %s s is %s model steps of %g s; one call computes at most "
                              "%.0f steps (%g s)", fn, zg_digits(h_comm, 10, num, sizeof num),
                        zg_digits(steps, 10, lim, sizeof lim), h, (double)ZG_MAX_STEPS_PER_CALL,
                        (double)ZG_MAX_STEPS_PER_CALL * h);
    n = floor(steps + 0.5);
    if (n < 1 || !zg_close(h_comm, n * h, h, ZG_STEP_TOLERANCE))
        return zg_error(inst, "%s: communicationStepSize %.17g is not a whole number of model steps of %g s", fn,
                        h_comm, h);
    if (!isfinite(t) || !zg_close(t, now, h, ZG_TIME_TOLERANCE))
        return zg_error(inst, "%s: currentCommunicationPoint %.17g is not the FMU's time %.17g (step %.0f)", fn, t, now,
                        (double)inst->k);
    count = (long long)n; /* 1 .. ZG_MAX_STEPS_PER_CALL */
    if (count > ZG_MAX_STEP_INDEX - inst->k)
        return zg_error(inst, "%s: the step would end at t = %s s, beyond the FMU's time range of %s s (2^42 model "
                              "steps of %g s)", fn, zg_number((double)(inst->k + count) * h, num, sizeof num),
                        zg_number(zg_time_range(inst), lim, sizeof lim), h);
    end = (double)(inst->k + count) * h;
    if (inst->stop_defined && end > inst->stop_time + ZG_TIME_TOLERANCE * h)
        return zg_error(inst, "%s: the step to t = %.17g would pass stopTime %.17g", fn, end, inst->stop_time);
    if (inst->y_valid && !inst->xn_valid) inst->predict = 1; /* the outputs were read for these very values */
    for (i = 0; i < count; ++i) {
        double *swap;
        if (!inst->xn_valid && zg_eval(inst, ZG_F_UPDATE, inst->x_next, NULL))
            return zg_error(inst, "%s: the model's update function failed at step %.0f", fn, (double)inst->k);
        bad = zg_first_nonfinite(inst->x_next, m->nx);
        if (bad >= 0) return zg_nonfinite_state(inst, fn, inst->x_next, bad, "the state");
        swap = inst->x;
        inst->x = inst->x_next;
        inst->x_next = swap;
        inst->k += 1;
        inst->xn_valid = 0; /* taken */
        zg_values_changed(inst);
        if (t_reached) *t_reached = zg_time(inst);
    }
    return ZG_OK;
}

/* ---- FMU state ---------------------------------------------------------------------------- */

static size_t zg_snapshot_values(const zg_model *m) {
    return (size_t)(m->nx + m->nu + m->np);
}

static int zg_snapshot_ok(zg_instance *inst, const char *fn, const zg_snapshot *s) {
    if (!s) {
        zg_error(inst, "%s: the FMU state is NULL", fn);
        return 0;
    }
    if (s->magic != ZG_SNAPSHOT_MAGIC || s->model != inst->model) {
        zg_error(inst, "%s: the FMU state was not made by this FMU", fn);
        return 0;
    }
    return 1;
}

/* The snapshot to write into: *state when it is one of ours, else a new one; NULL after logging. */
static zg_snapshot *zg_snapshot_for(zg_instance *inst, const char *fn, zg_snapshot *const *state) {
    zg_snapshot *s = *state;
    if (s && !zg_snapshot_ok(inst, fn, s)) return NULL;
    if (!s) {
        s = (zg_snapshot *)inst->alloc(1, sizeof(zg_snapshot) + sizeof(double) * (zg_snapshot_values(inst->model) + 1));
        if (!s) {
            zg_error(inst, "%s: out of memory", fn);
            return NULL;
        }
    }
    s->magic = ZG_SNAPSHOT_MAGIC;
    s->model = inst->model;
    return s;
}

zg_status zg_get_state(zg_instance *inst, const char *fn, zg_snapshot **state) {
    const zg_model *m = inst->model;
    zg_snapshot *s;
    if (!state) return zg_error(inst, "%s: the pointer to the FMU state is NULL", fn);
    s = zg_snapshot_for(inst, fn, state);
    if (!s) return ZG_ERROR;
    s->mode = inst->mode;
    s->x_valid = inst->x_valid;
    s->stop_defined = inst->stop_defined;
    s->k = inst->k;
    s->k_start = inst->k_start;
    s->stop_time = inst->stop_time;
    memcpy(s->data, inst->x, sizeof(double) * (size_t)m->nx);
    memcpy(s->data + m->nx, inst->u, sizeof(double) * (size_t)m->nu);
    memcpy(s->data + m->nx + m->nu, inst->p, sizeof(double) * (size_t)m->np);
    *state = s;
    return ZG_OK;
}

zg_status zg_set_state(zg_instance *inst, const char *fn, const zg_snapshot *s) {
    const zg_model *m = inst->model;
    if (!zg_snapshot_ok(inst, fn, s)) return ZG_ERROR;
    inst->mode = s->mode;
    inst->x_valid = s->x_valid;
    inst->stop_defined = s->stop_defined;
    inst->k = s->k;
    inst->k_start = s->k_start;
    inst->stop_time = s->stop_time;
    memcpy(inst->x, s->data, sizeof(double) * (size_t)m->nx);
    memcpy(inst->u, s->data + m->nx, sizeof(double) * (size_t)m->nu);
    memcpy(inst->p, s->data + m->nx + m->nu, sizeof(double) * (size_t)m->np);
    zg_values_changed(inst);
    return ZG_OK;
}

zg_status zg_free_state(zg_instance *inst, const char *fn, zg_snapshot **state) {
    if (!state) return zg_error(inst, "%s: the pointer to the FMU state is NULL", fn);
    if (!*state) return ZG_OK;
    if (!zg_snapshot_ok(inst, fn, *state)) return ZG_ERROR;
    (*state)->magic = 0;
    inst->dealloc(*state);
    *state = NULL;
    return ZG_OK;
}

/* Serialized layout (host byte order): "ZGFMUS02", the token in 40 bytes, int32 mode, x_valid,
 * stop_defined, nx, nu, np, int64 k, k_start, double stop_time, then nx + nu + np doubles (x, u, p). */
#define ZG_SERIAL_MAGIC "ZGFMUS02"
#define ZG_TOKEN_BYTES 40
#define ZG_HEADER_BYTES (8 + ZG_TOKEN_BYTES + 6 * 4 + 2 * 8 + 8)

static size_t zg_serial_size(const zg_model *m) {
    return ZG_HEADER_BYTES + sizeof(double) * zg_snapshot_values(m);
}

zg_status zg_serialized_size(zg_instance *inst, const char *fn, const zg_snapshot *state, size_t *size) {
    if (!zg_snapshot_ok(inst, fn, state)) return ZG_ERROR;
    if (!size) return zg_error(inst, "%s: the pointer to the size is NULL", fn);
    *size = zg_serial_size(inst->model);
    return ZG_OK;
}

static void zg_put(unsigned char **at, const void *v, size_t n) {
    memcpy(*at, v, n);
    *at += n;
}

static void zg_take(const unsigned char **at, void *v, size_t n) {
    memcpy(v, *at, n);
    *at += n;
}

zg_status zg_serialize(zg_instance *inst, const char *fn, const zg_snapshot *s, unsigned char *bytes, size_t size) {
    const zg_model *m = inst->model;
    char token[ZG_TOKEN_BYTES];
    int ints[6];
    long long ks[2];
    unsigned char *at = bytes;
    if (!zg_snapshot_ok(inst, fn, s)) return ZG_ERROR;
    if (!bytes) return zg_error(inst, "%s: the byte array is NULL", fn);
    if (size != zg_serial_size(m))
        return zg_error(inst, "%s: size is %lu, but the serialized FMU state takes %lu bytes", fn,
                        (unsigned long)size, (unsigned long)zg_serial_size(m));
    memset(token, 0, sizeof token);
    strncpy(token, m->token, sizeof token - 1);
    ints[0] = s->mode;
    ints[1] = s->x_valid;
    ints[2] = s->stop_defined;
    ints[3] = m->nx;
    ints[4] = m->nu;
    ints[5] = m->np;
    ks[0] = s->k;
    ks[1] = s->k_start;
    zg_put(&at, ZG_SERIAL_MAGIC, 8);
    zg_put(&at, token, sizeof token);
    zg_put(&at, ints, sizeof ints);
    zg_put(&at, ks, sizeof ks);
    zg_put(&at, &s->stop_time, sizeof s->stop_time);
    zg_put(&at, s->data, sizeof(double) * zg_snapshot_values(m));
    return ZG_OK;
}

/* Why the fields of a serialized FMU state are not a state this FMU can be in, or NULL; values
 * points to the n doubles x, u, p (unaligned bytes). */
static const char *zg_corrupt(const int ints[6], const long long ks[2], double stop_time, const unsigned char *values,
                              size_t n) {
    size_t i;
    double v;
    if (ints[0] != ZG_INSTANTIATED && ints[0] != ZG_INITIALIZATION && ints[0] != ZG_STEP && ints[0] != ZG_EVENT &&
        ints[0] != ZG_TERMINATED && ints[0] != ZG_ERROR_STATE)
        return "an unknown mode";
    if ((ints[1] != 0 && ints[1] != 1) || (ints[2] != 0 && ints[2] != 1)) return "a flag that is neither 0 nor 1";
    if (ks[0] < -ZG_MAX_STEP_INDEX || ks[0] > ZG_MAX_STEP_INDEX || ks[1] < -ZG_MAX_STEP_INDEX ||
        ks[1] > ZG_MAX_STEP_INDEX)
        return "a step index outside the FMU's time range";
    if (ints[2] && !isfinite(stop_time)) return "a stop time that is not finite";
    for (i = 0; i < n; ++i) {
        memcpy(&v, values + i * sizeof v, sizeof v);
        if (!isfinite(v)) return "a value that is not finite";
    }
    return NULL;
}

zg_status zg_deserialize(zg_instance *inst, const char *fn, const unsigned char *bytes, size_t size,
                         zg_snapshot **state) {
    const zg_model *m = inst->model;
    const size_t nvalues = zg_snapshot_values(m);
    char magic[8], token[ZG_TOKEN_BYTES];
    const char *why;
    int ints[6];
    long long ks[2];
    double stop_time;
    const unsigned char *at = bytes;
    zg_snapshot *s;
    if (!bytes) return zg_error(inst, "%s: the byte array is NULL", fn);
    if (!state) return zg_error(inst, "%s: the pointer to the FMU state is NULL", fn);
    if (size != zg_serial_size(m))
        return zg_error(inst, "%s: size is %lu, but a serialized FMU state of this FMU takes %lu bytes", fn,
                        (unsigned long)size, (unsigned long)zg_serial_size(m));
    zg_take(&at, magic, 8);
    zg_take(&at, token, sizeof token);
    zg_take(&at, ints, sizeof ints);
    zg_take(&at, ks, sizeof ks);
    zg_take(&at, &stop_time, sizeof stop_time);
    token[sizeof token - 1] = '\0';
    if (memcmp(magic, ZG_SERIAL_MAGIC, 8) != 0 || strcmp(token, m->token) != 0 || ints[3] != m->nx ||
        ints[4] != m->nu || ints[5] != m->np)
        return zg_error(inst, "%s: the serialized FMU state was not made by this FMU", fn);
    why = zg_corrupt(ints, ks, stop_time, at, nvalues);
    if (why) return zg_error(inst, "%s: the serialized FMU state is corrupt (%s)", fn, why);
    s = zg_snapshot_for(inst, fn, state);
    if (!s) return ZG_ERROR;
    s->mode = ints[0];
    s->x_valid = ints[1];
    s->stop_defined = ints[2];
    s->k = ks[0];
    s->k_start = ks[1];
    s->stop_time = stop_time;
    zg_take(&at, s->data, sizeof(double) * nvalues);
    *state = s;
    return ZG_OK;
}

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif
