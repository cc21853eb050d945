/* zg_instance.h - one FMU instance, shared by the FMI 2.0 and FMI 3.0 layers (zerog-fmu).
 *
 * An instance owns its buffers (state x, inputs u, parameters p, outputs y) and the work arrays
 * of the generated CasADi functions, so instances in one process are independent. The FMI
 * layers translate their calls into these functions, which check the mode (the standard's state
 * machine), the arguments and the values, and log why a call is refused.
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
    ZG_STEP = 4,
    ZG_EVENT = 8, /* FMI 3.0 only, when the importer asked for event mode */
    ZG_TERMINATED = 16
};
#define ZG_ANY_MODE (ZG_INSTANTIATED | ZG_INITIALIZATION | ZG_STEP | ZG_EVENT | ZG_TERMINATED)

/* Log categories, as declared in modelDescription.xml (LogCategories). */
enum { ZG_LOG_EVENTS, ZG_LOG_WARNING, ZG_LOG_ERROR, ZG_LOG_ALL, ZG_NCATEGORIES };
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
    int mode;
    int scalar_vrs;          /* 1: a value reference names one element (FMI 2.0); 0: an array */
    int event_mode_used;     /* FMI 3.0: exit from initialization goes to event mode */
    int logging_on;
    int category_on[ZG_NCATEGORIES];
    zg_sink sink;
    void *importer_env;      /* componentEnvironment / instanceEnvironment */
    void (*importer_logger)(void); /* the importer's callback, cast back by the FMI layer */
    zg_calloc alloc;
    zg_dealloc dealloc;
    long long k;             /* step index: t = k h */
    long long k_start;       /* step index of the start time */
    double *x, *x_next, *u, *p, *y;
    int x_valid;             /* x == initial(p) for the current p (before the end of initialization) */
    int y_valid;             /* y == output(x, u, p, k) for the current values */
    int *vr_index;           /* value reference -> index into model->vars, -1 when unknown */
    unsigned int vr_count;   /* one past the largest value reference */
    const double **arg;
    double **res;
    zg_int *iw;
    double *w;
    int mem[3];
};

/* Instantiation. Returns NULL (after logging why, where a sink exists) on failure. */
zg_instance *zg_new(const zg_model *model, const char *name, int scalar_vrs, int logging_on, zg_sink sink,
                    void *importer_env, void (*importer_logger)(void), zg_calloc alloc, zg_dealloc dealloc);
void zg_free(zg_instance *inst);
/* The instance behind an importer's handle, or NULL when it is not one of ours. */
zg_instance *zg_checked(void *handle);

void zg_log(zg_instance *inst, zg_status status, int category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
zg_status zg_error(zg_instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* 1 when inst is in one of the modes, else logs why and returns 0. */
int zg_allowed(zg_instance *inst, const char *fn, int modes);
const char *zg_mode_name(int mode);

zg_status zg_set_logging(zg_instance *inst, const char *fn, int on, size_t n, const char *const categories[]);
zg_status zg_set_start_time(zg_instance *inst, const char *fn, double start_time);
zg_status zg_enter_initialization(zg_instance *inst, const char *fn);
zg_status zg_exit_initialization(zg_instance *inst, const char *fn);
zg_status zg_terminate(zg_instance *inst, const char *fn);
zg_status zg_reset(zg_instance *inst, const char *fn);
zg_status zg_get_float64(zg_instance *inst, const char *fn, const unsigned int vrs[], size_t nvr, double values[],
                         size_t nvalues);
zg_status zg_set_float64(zg_instance *inst, const char *fn, const unsigned int vrs[], size_t nvr,
                         const double values[], size_t nvalues);
/* Getters and setters of types this FMU has no variables of. */
zg_status zg_no_variables(zg_instance *inst, const char *fn, const char *type, const unsigned int vrs[], size_t nvr,
                          int modes);
zg_status zg_do_step(zg_instance *inst, const char *fn, double t, double h_comm, double *t_reached);
zg_status zg_unsupported(zg_instance *inst, const char *fn, const char *why);
double zg_time(const zg_instance *inst);
const zg_variable *zg_variable_of(const zg_instance *inst, unsigned int vr);
const zg_dependency *zg_dependencies_of(const zg_instance *inst, unsigned int output_vr);

/* FMU state (rollback) and its serialization. */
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
