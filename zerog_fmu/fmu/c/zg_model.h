/* zg_model.h - what the generic FMI layer knows of a model (zerog-fmu).
 *
 * The generated file <id>_model.c fills one zg_model: the interface variables, the output
 * dependencies and the four CasADi functions of the fixed-step semantics (t = k h)
 *
 *     initial(p)         -> x0
 *     output(x, u, p, k) -> y             y_k     = output(x_k, u_k, p, k)
 *     update(x, u, p, k) -> x_next        x_{k+1} = update(x_k, u_k, p, k)
 *     output_update(x, u, p, k) -> y, x_next   the two in one function (their common parts once)
 *
 * Nothing here depends on the FMI version: zg_fmi2.c and zg_fmi3.c both read this table.
 * Every symbol is hidden: the shared library exports the FMI functions only.
 */
#ifndef ZG_MODEL_H
#define ZG_MODEL_H

#include <stddef.h>

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

/* The integer type of the generated CasADi code (CodeGenerator option casadi_int). */
typedef long long int zg_int;

typedef enum { ZG_INDEPENDENT, ZG_INPUT, ZG_OUTPUT, ZG_PARAMETER } zg_causality;
typedef enum { ZG_CONTINUOUS, ZG_DISCRETE, ZG_TUNABLE, ZG_FIXED } zg_variability;

/* One interface variable: a scalar, a vector or a row-major matrix of doubles. Its elements
 * have the value references vr .. vr + size - 1 (FMI 2.0 addresses each element, FMI 3.0 the
 * whole array by vr) and live at offset .. offset + size - 1 of the buffer of its causality. */
typedef struct {
    const char *name;
    unsigned int vr;
    zg_causality causality;
    zg_variability variability;
    int offset;
    int size;
    int ndims;
    const int *dims;      /* ndims extents, row-major */
    const double *start;  /* size values, or NULL */
    const double *min;    /* size values, or NULL when unbounded below */
    const double *max;    /* size values, or NULL when unbounded above */
} zg_variable;

/* The inputs an output depends on at the same step (direct feed-through). */
typedef struct {
    unsigned int output_vr;
    int n;
    const unsigned int *input_vrs;
} zg_dependency;

/* The generated functions, in the order of zg_model's functions. */
enum { ZG_F_INITIAL, ZG_F_OUTPUT, ZG_F_UPDATE, ZG_F_OUTPUT_UPDATE, ZG_NFUNCTIONS };

/* Entry points of one generated CasADi function. */
typedef struct {
    int (*eval)(const double **arg, double **res, zg_int *iw, double *w, int mem);
    int (*work)(zg_int *sz_arg, zg_int *sz_res, zg_int *sz_iw, zg_int *sz_w);
    int (*checkout)(void);
    void (*release)(int mem);
    void (*incref)(void);
    void (*decref)(void);
} zg_function;

typedef struct {
    const char *identifier;
    const char *token;       /* FMI 2.0 guid, FMI 3.0 instantiationToken */
    double step;             /* h [s] */
    int nx, nu, ny, np;
    int nvars;
    const zg_variable *vars; /* sorted by vr; in FMI 3.0 vars[0] is the independent variable time */
    const char *const *state_names;
    int ndeps;
    const zg_dependency *deps;
    zg_function functions[ZG_NFUNCTIONS]; /* indexed by ZG_F_* */
} zg_model;

/* Defined by the generated <id>_model.c. */
const zg_model *zg_model_definition(void);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif /* ZG_MODEL_H */
