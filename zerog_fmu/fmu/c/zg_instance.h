/* zg_instance.h - one FMU instance, shared by the FMI 2.0 and FMI 3.0 layers (zerog-fmu).
 *
 * An instance owns its buffers (state x, inputs u, parameters p, outputs y) and the work arrays
 * of the generated CasADi functions, so instances in one process are independent. The FMI
 * layers translate their calls into these functions, giving each the modes the standard's state
 * table allows it in; the functions check the mode, the arguments and the values, and log why a
 * call is refused (docs/fmu.md lists every rule).
 *
 * Status policy: a refused value (not finite, outside its min/max) returns ZG_DISCARD and changes
 * nothing; anything else refused (wrong mode, unknown value reference, NULL pointer, wrong size,
 * a step the FMU cannot take, a model evaluation that fails) returns ZG_ERROR and puts the
 * instance into the standard's error state: FMI 2.0 "error", FMI 3.0 Terminated. From there only
 * getters (for debugging), the FMU state functions, reset and free are allowed.
 */
#ifndef ZG_INSTANCE_H
#define ZG_INSTANCE_H

#include <stddef.h>

#include "zg_model.h"

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

/* Same numbers as fmi2Status and fmi3Status. */
typedef enum { ZG_OK = 0, ZG_WARNING = 1, ZG_DISCARD = 2, ZG_ERROR = 3, ZG_FATAL = 4 } zg_status;

/* Modes of the state machine (bit flags, so a call states the modes it is allowed in). */
enum {
    ZG_INSTANTIATED = 1,
    ZG_INITIALIZATION = 2,
    ZG_STEP = 4,        /* FMI 2.0 stepComplete, FMI 3.0 Step Mode */
    ZG_EVENT = 8,       /* FMI 3.0 only, when the importer asked for event mode */
    ZG_TERMINATED = 16, /* FMI 3.0 also after an error */
    ZG_ERROR_STATE = 32 /* FMI 2.0 only: after a call returned fmi2Error */
};
#define ZG_ANY_MODE (ZG_INSTANTIATED | ZG_INITIALIZATION | ZG_STEP | ZG_EVENT | ZG_TERMINATED | ZG_ERROR_STATE)

/* Limits of the time base. The time is t = k h with the step index k; |k| <= ZG_MAX_STEP_INDEX
 * keeps t = k h exact to a thousandth of a step (2^42 steps: 139 years at 1 kHz), and one doStep
 * computes at most ZG_MAX_STEPS_PER_CALL model steps (1000 s at 1 kHz), so that a mistaken step
 * size is refused at once instead of running for hours. */
#define ZG_MAX_STEP_INDEX 4398046511104LL
#define ZG_MAX_STEPS_PER_CALL 1000000LL
/* Tolerances, as fractions of the model step h: a communication step size or start time must be a
 * whole number of steps to a millionth of a step; the importer's time may drift further from
 * k h (importers that add up t += h lose about k * 1e-16 t), up to a thousandth of a step.
 * (modeldescription.py reads these four lines into the FMU's vendor annotation <Stepping>.) */
#define ZG_STEP_TOLERANCE 1e-6
#define ZG_TIME_TOLERANCE 1e-3

/* Log categories, as declared in modelDescription.xml (LogCategories). */
enum { ZG_LOG_EVENTS, ZG_LOG_WARNING, ZG_LOG_DISCARD, ZG_LOG_ERROR, ZG_LOG_ALL, ZG_NCATEGORIES };
extern const char *const zg_category_names[ZG_NCATEGORIES];

typedef struct zg_instance zg_instance;
typedef struct zg_snapshot zg_snapshot;

/* Delivers one formatted message to the importer's logger (set by the FMI layer). */
typedef void (*zg_sink)(zg_instance *inst, zg_status status, const char *category, const char *message);
typedef void *(*zg_calloc)(size_t n, size_t size);
typedef void (*zg_dealloc)(void *p);

struct zg_instance {
    unsigned int magic;
    const zg_model *model;
    char *name;
    int fmi_version;         /* 2: a value reference names one element; 3: a whole array */
    int mode;
    int event_mode_used;     /* FMI 3.0: exit from initialization goes to event mode */
    int logging_on;
    int category_on[ZG_NCATEGORIES];
    zg_sink sink;
    void *importer_env;      /* componentEnvironment / instanceEnvironment */
    void (*importer_logger)(void); /* the importer's callback, cast back by the FMI layer */
    zg_calloc alloc;
    zg_dealloc dealloc;
    long long k;             /* step index: t = k h, |k| <= ZG_MAX_STEP_INDEX */
    long long k_start;       /* step index of the start time */
    int stop_defined;        /* the importer gave a stop time; stepping past it is refused */
    double stop_time;
    double *x, *x_next, *u, *p, *y;
    int x_valid;             /* x == initial(p) for the current p (before the end of initialization) */
    int y_valid;             /* y == output(x, u, p, k) for the current values */
    int xn_valid;            /* y_valid, and x_next == update(x, u, p, k) computed with y */
    int predict;             /* get computes x_next with y (zg_instance.c's comment) */
    int *vr_index;           /* value reference -> index into model->vars, -1 when unknown */
    unsigned int vr_count;   /* one past the largest value reference */
    const double **arg;
    double **res;
    zg_int *iw;
    double *w;
    int mem[ZG_NFUNCTIONS];
};

/* Instantiation. Returns NULL (after logging why, where a sink exists) on failure. */
zg_instance *zg_new(const zg_model *model, int fmi_version, const char *name, int logging_on, zg_sink sink,
                    void *importer_env, void (*importer_logger)(void), zg_calloc alloc, zg_dealloc dealloc);
void zg_free(zg_instance *inst);
/* The instance behind an importer's handle, or NULL when it is not one of ours. */
zg_instance *zg_checked(void *handle);
/* 1 when an instance name has a character other than white space (FMI 2.0 and 3.0 ask for one). */
int zg_valid_name(const char *name);

void zg_log(zg_instance *inst, zg_status status, int category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
/* Logs an error, enters the error state (FMI 2.0 error, FMI 3.0 Terminated), returns ZG_ERROR. */
zg_status zg_error(zg_instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Logs why a value was refused (nothing changed, the simulation may go on), returns ZG_DISCARD. */
zg_status zg_discard(zg_instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* 1 when inst is in one of the modes, else logs why (an error) and returns 0. */
int zg_allowed(zg_instance *inst, const char *fn, int modes);
const char *zg_mode_name(int mode);

zg_status zg_set_logging(zg_instance *inst, const char *fn, int on, size_t n, const char *const categories[]);
/* Start time, and the stop time when stop_defined (fmi2SetupExperiment, fmi3EnterInitializationMode). */
zg_status zg_set_experiment(zg_instance *inst, const char *fn, double start_time, int stop_defined,
                            double stop_time);
zg_status zg_enter_initialization(zg_instance *inst, const char *fn);
zg_status zg_exit_initialization(zg_instance *inst, const char *fn);
zg_status zg_terminate(zg_instance *inst, const char *fn, int modes);
zg_status zg_reset(zg_instance *inst, const char *fn);
/* Getters and setters of the Float64 (Real) variables, allowed in ``modes``. In the instantiated
 * state a getter returns start values only (inputs, parameters). */
zg_status zg_get_float64(zg_instance *inst, const char *fn, int modes, const unsigned int vrs[], size_t nvr,
                         double values[], size_t nvalues);
zg_status zg_set_float64(zg_instance *inst, const char *fn, int modes, const unsigned int vrs[], size_t nvr,
                         const double values[], size_t nvalues);
/* Getters and setters of types this FMU has no variables of. */
zg_status zg_no_variables(zg_instance *inst, const char *fn, const char *type, const unsigned int vrs[], size_t nvr,
                          int modes);
zg_status zg_do_step(zg_instance *inst, const char *fn, double t, double h_comm, double *t_reached);
/* A function this FMU does not provide: an error (after the mode check of ``modes``). */
zg_status zg_unsupported(zg_instance *inst, const char *fn, int modes, const char *why);
double zg_time(const zg_instance *inst);
const zg_variable *zg_variable_of(const zg_instance *inst, unsigned int vr);
const zg_dependency *zg_dependencies_of(const zg_instance *inst, unsigned int output_vr);

/* FMU state (rollback) and its serialization; allowed in every mode. */
zg_status zg_get_state(zg_instance *inst, const char *fn, zg_snapshot **state);
zg_status zg_set_state(zg_instance *inst, const char *fn, const zg_snapshot *state);
zg_status zg_free_state(zg_instance *inst, const char *fn, zg_snapshot **state);
zg_status zg_serialized_size(zg_instance *inst, const char *fn, const zg_snapshot *state, size_t *size);
zg_status zg_serialize(zg_instance *inst, const char *fn, const zg_snapshot *state, unsigned char *bytes,
                       size_t size);
zg_status zg_deserialize(zg_instance *inst, const char *fn, const unsigned char *bytes, size_t size,
                         zg_snapshot **state);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif /* ZG_INSTANCE_H */
