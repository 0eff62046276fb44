/* FMI Model-Exchange wrapper of a pbc-bond model (FMI 2.0 or 3.0, chosen by FMI_VERSION).
 *
 * The model's equations are casadi-generated C functions (model_functions.c), declared in
 * model_data.h together with the sizes, start values, nominals and event data that
 * pbc_bond.fmi writes for each export:
 *
 *   pbc_eval(x, p, t, u)      -> dx/dt, y, (g, dg/dt)  (states: the DAE's states, then its ledger
 *                                                      quadratures; y: the columns of Result.to_csv;
 *                                                      g: the NZ event indicators, the NE events with
 *                                                      a reset first, then the relations of dx/dt;
 *                                                      dg/dt of the NE)
 *   pbc_reset(x, p, t, u)     -> x after event 0, ...  (the state after each event's reset)
 *   pbc_x0(p)                 -> x(0)                  (initial states as functions of the parameters)
 *   pbc_jvp(x, p, t, u, seed) -> J seed                (J = d(dx/dt, y)/d(x, u), exact: forward mode)
 *   pbc_clock(p)              -> period, phases        (time events: t = phase + k period)
 *
 * P_FOLLOWS[i] >= 0: parameter i takes the value of parameter P_FOLLOWS[i] unless the importer
 * sets it (a default that follows another parameter).
 *
 * STOP_P (model_data.h) is the index of the stop parameter (-1: none): a time event at its value,
 * where the FMU requests termination (terminateSimulation), unless the importer's own stop time
 * (fmi2SetupExperiment / fmi3EnterInitializationMode) is not later.
 *
 * Value references: 0 time, then parameters, inputs, states, derivatives, outputs, indicators
 * (VR_P, VR_U, VR_X, VR_DX, VR_Y, VR_Z in model_data.h).
 *
 * A relation's indicator changes nothing at its event (the integrator restarts past the
 * breakpoint).  A state event with a reset fires when its indicator g has crossed zero in its direction and is still
 * moving that way (direction -1: g <= 0 and dg/dt < 0), so that a reset that reverses the
 * motion does not fire again at the same instant; a time event changes no value (the clocks
 * are smooth functions of time): it stops the integrator at each switching edge so that it
 * restarts there with small steps instead of stepping into the edge.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model_data.h"

#if FMI_VERSION == 2
#include "fmi2Functions.h"
typedef fmi2Status Status;
#define OK fmi2OK
#define WARNING fmi2Warning
#define ERROR fmi2Error
#else
#include "fmi3Functions.h"
typedef fmi3Status Status;
#define OK fmi3OK
#define WARNING fmi3Warning
#define ERROR fmi3Error
#endif

typedef int (*casadi_fun)(const double **arg, double **res, long long int *iw, double *w, int mem);
typedef int (*casadi_work)(long long int *sz_arg, long long int *sz_res, long long int *sz_iw, long long int *sz_w);

typedef enum { INSTANTIATED, INITIALIZATION, EVENT, CONTINUOUS, TERMINATED } Mode;

typedef struct {
    char *name;
    Mode mode;
    int logging;
    double time;
    double p[NP + 1];
    double u[NU + 1];
    double x[NX + 1];
    double dx[NX + 1];
    double y[NY + 1];
    double z[NZ + NE + 1];  /* indicators, then the rates of the NE with a reset */
    double after[NE * NX + 1];  /* the state after each event's reset */
    double seed[NX + NU + 1];
    double jv[NX + NY + 1];
    int x_set[NX + 1];     /* a state set by the importer before initialization keeps its value */
    int p_set[NP + 1];     /* a parameter set by the importer no longer follows another */
    int stop_defined;      /* the importer's stop time, if it gave one */
    double stop_time;
    int dirty;
    int resets;            /* resets applied in this event mode (a bound against Zeno loops) */
    /* casadi work memory, large enough for every function */
    const double **arg;
    double **res;
    long long int *iw;
    double *w;
#if FMI_VERSION == 2
    const fmi2CallbackFunctions *cb;
#else
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
#endif
} Instance;

static void logf_(Instance *c, Status s, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!c) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
#if FMI_VERSION == 2
    if (c->cb && c->cb->logger && (c->logging || s != OK))
        c->cb->logger(c->cb->componentEnvironment, c->name, s, s == OK ? "logAll" : "logStatusError", "%s", buf);
#else
    if (c->log && (c->logging || s != OK)) c->log(c->env, s, s == OK ? "logAll" : "logStatusError", buf);
#endif
}

static const casadi_work WORKS[] = {pbc_eval_work, pbc_reset_work, pbc_x0_work, pbc_jvp_work, pbc_clock_work};

static int alloc_work(Instance *c) {
    long long int na = 0, nr = 0, ni = 0, nw = 0;
    size_t k;
    for (k = 0; k < sizeof WORKS / sizeof WORKS[0]; k++) {
        long long int a, r, i, w;
        if (WORKS[k](&a, &r, &i, &w)) return 1;
        if (a > na) na = a;
        if (r > nr) nr = r;
        if (i > ni) ni = i;
        if (w > nw) nw = w;
    }
    c->arg = (const double **)calloc((size_t)na + 8, sizeof(double *));  /* eval4 fills 5 */
    c->res = (double **)calloc((size_t)nr + 8, sizeof(double *));
    c->iw = (long long int *)calloc((size_t)ni + 1, sizeof(long long int));
    c->w = (double *)calloc((size_t)nw + 1, sizeof(double));
    return !(c->arg && c->res && c->iw && c->w);
}

/* f(x, p, t, u[, extra]) -> out0, out1, out2 */
static int eval4(Instance *c, casadi_fun f, const double *extra, double *out0, double *out1, double *out2) {
    c->arg[0] = c->x;
    c->arg[1] = c->p;
    c->arg[2] = &c->time;
    c->arg[3] = c->u;
    c->arg[4] = extra;
    c->res[0] = out0;
    c->res[1] = out1;
    c->res[2] = out2;
    return f(c->arg, c->res, c->iw, c->w, 0);
}

static int initial_states(Instance *c) {
    double x0[NX + 1];
    int i;
    c->arg[0] = c->p;
    c->res[0] = x0;
    if (pbc_x0(c->arg, c->res, c->iw, c->w, 0)) return 1;
    for (i = 0; i < NX; i++)
        if (!c->x_set[i]) c->x[i] = x0[i];
    c->dirty = 1;
    return 0;
}

static int update(Instance *c) {
    if (c->mode == INSTANTIATED || c->mode == INITIALIZATION)
        if (initial_states(c)) return 1;
    if (!c->dirty) return 0;
    if (eval4(c, pbc_eval, NULL, c->dx, c->y, c->z)) {
        logf_(c, ERROR, "the model equations could not be evaluated at t = %g", c->time);
        return 1;
    }
    c->dirty = 0;
    return 0;
}

static void changed(Instance *c) { c->dirty = 1; }

/* Parameters not set by the importer take the value of the one they follow. */
static void follow(Instance *c) {
    int i;
    for (i = 0; i < NP; i++)
        if (P_FOLLOWS[i] >= 0 && !c->p_set[i]) c->p[i] = c->p[P_FOLLOWS[i]];
}

/* The stop parameter's time if the FMU is to request termination there (the importer's stop
 * time is later or not given), else INFINITY. */
static double own_stop(Instance *c) {
    double te;
    if (STOP_P < 0) return INFINITY;
    te = c->p[STOP_P];
    if (c->stop_defined && !(te < c->stop_time * (1.0 - 1e-9))) return INFINITY;
    return te;
}

/* Whether the time has reached the stop parameter's (within FMPy's isclose, 1e-9 relative). */
static int stop_reached(Instance *c) {
    double te = own_stop(c);
    return isfinite(te) && c->time >= te - 1e-9 * fabs(te);
}

/* The next clock edge or stop time strictly after t (INFINITY if none). */
static double next_time_event(Instance *c) {
    double out[NCLOCK_OUT + 1], best = INFINITY, eps = 1e-12 * (fabs(c->time) > 1.0 ? fabs(c->time) : 1.0);
    double te = own_stop(c);
    int k, j, at = 0;
    if (isfinite(te) && !stop_reached(c)) best = te;
    if (NCLOCK == 0) return best;
    c->arg[0] = c->p;
    c->res[0] = out;
    if (pbc_clock(c->arg, c->res, c->iw, c->w, 0)) return best;
    for (k = 0; k < NCLOCK; k++) {
        double period = out[at];
        for (j = 0; j < CLOCK_PHASES[k]; j++) {
            double phase = out[at + 1 + j], te;
            if (!(period > 0)) continue;
            te = phase + (floor((c->time - phase) / period) + 1.0) * period;
            while (te <= c->time + eps) te += period;
            while (te - period > c->time + eps) te -= period;
            if (te < best) best = te;
        }
        at += 1 + CLOCK_PHASES[k];
    }
    return best;
}

/* Apply the first state event whose indicator has crossed in its direction; 1 if one fired. */
static int state_events(Instance *c, int *fired) {
    int i, j;
    *fired = 0;
    if (NE == 0) return 0;
    if (update(c)) return 1;
    for (i = 0; i < NE; i++) {
        double g = c->z[i], rate = c->z[NZ + i];
        int hit = EVENT_DIRECTION[i] < 0 ? (g <= 0 && rate < 0) : (g >= 0 && rate > 0);
        if (hit) {
            if (++c->resets > 1000) {
                logf_(c, ERROR, "t = %g: event %d fired 1000 times at one instant (Zeno behaviour?)", c->time, i);
                return 1;
            }
            if (eval4(c, pbc_reset, NULL, c->after, NULL, NULL)) return 1;
            for (j = 0; j < NX; j++) c->x[j] = c->after[i * NX + j];
            changed(c);
            logf_(c, OK, "t = %.17g: event %d", c->time, i);
            *fired = 1;
            return 0;
        }
    }
    return 0;
}

static Instance *instantiate(const char *name, const char *token, int logging) {
    Instance *c;
    int i;
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) return NULL;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->name = (char *)malloc(strlen(name ? name : "") + 1);
    if (!c->name || alloc_work(c)) {
        free(c->name);
        free(c);
        return NULL;
    }
    strcpy(c->name, name ? name : "");
    c->logging = logging;
    for (i = 0; i < NP; i++) c->p[i] = P_START[i];
    for (i = 0; i < NU; i++) c->u[i] = U_START[i];
    for (i = 0; i < NX; i++) c->x[i] = X_START[i];
    c->mode = INSTANTIATED;
    changed(c);
    return c;
}

static void free_instance(Instance *c) {
    if (!c) return;
    free(c->name);
    free((void *)c->arg);
    free(c->res);
    free(c->iw);
    free(c->w);
    free(c);
}

static void reset_instance(Instance *c) {
    int i;
    for (i = 0; i < NP; i++) c->p[i] = P_START[i], c->p_set[i] = 0;
    for (i = 0; i < NU; i++) c->u[i] = U_START[i];
    for (i = 0; i < NX; i++) c->x[i] = X_START[i], c->x_set[i] = 0;
    c->time = 0;
    c->mode = INSTANTIATED;
    changed(c);
}

static Status get_real(Instance *c, const unsigned int vr[], size_t n, double v[]) {
    size_t k;
    if (update(c)) return ERROR;
    for (k = 0; k < n; k++) {
        unsigned int r = vr[k];
        if (r == 0) v[k] = c->time;
        else if (r < VR_U) v[k] = c->p[r - VR_P];
        else if (r < VR_X) v[k] = c->u[r - VR_U];
        else if (r < VR_DX) v[k] = c->x[r - VR_X];
        else if (r < VR_Y) v[k] = c->dx[r - VR_DX];
        else if (r < VR_Z) v[k] = c->y[r - VR_Y];
        else if (r < VR_END) v[k] = c->z[r - VR_Z];
        else {
            logf_(c, ERROR, "get: unknown value reference %u", r);
            return ERROR;
        }
    }
    return OK;
}

static Status set_real(Instance *c, const unsigned int vr[], size_t n, const double v[]) {
    size_t k;
    for (k = 0; k < n; k++) {
        unsigned int r = vr[k];
        if (r >= VR_P && r < VR_U) {
            if (c->mode != INSTANTIATED && c->mode != INITIALIZATION && c->mode != EVENT) {
                logf_(c, ERROR, "set: a parameter is tunable at events only");
                return ERROR;
            }
            c->p[r - VR_P] = v[k];
            c->p_set[r - VR_P] = 1;
        } else if (r >= VR_U && r < VR_X) {
            c->u[r - VR_U] = v[k];
        } else if (r >= VR_X && r < VR_DX && (c->mode == INSTANTIATED || c->mode == INITIALIZATION)) {
            c->x[r - VR_X] = v[k];
            c->x_set[r - VR_X] = 1;
        } else {
            logf_(c, ERROR, "set: value reference %u cannot be set", r);
            return ERROR;
        }
    }
    follow(c);
    changed(c);
    return OK;
}

static Status directional(Instance *c, const unsigned int unknown[], size_t nu, const unsigned int known[],
                          size_t nk, const double seed[], double out[]) {
    size_t a, b;
    memset(c->seed, 0, sizeof c->seed);
    for (b = 0; b < nk; b++) {
        unsigned int k = known[b];
        if (k >= VR_X && k < VR_DX) c->seed[k - VR_X] += seed[b];
        else if (k >= VR_U && k < VR_X) c->seed[NX + (k - VR_U)] += seed[b];
        else {
            logf_(c, ERROR, "directional derivative: %u is not a state or an input", k);
            return ERROR;
        }
    }
    if (update(c) || eval4(c, pbc_jvp, c->seed, c->jv, NULL, NULL)) return ERROR;
    for (a = 0; a < nu; a++) {
        unsigned int r = unknown[a];
        if (r >= VR_DX && r < VR_Y) out[a] = c->jv[r - VR_DX];
        else if (r >= VR_Y && r < VR_Z) out[a] = c->jv[NX + (r - VR_Y)];
        else {
            logf_(c, ERROR, "directional derivative: %u is not a derivative or an output", r);
            return ERROR;
        }
    }
    return OK;
}

static Status exit_initialization(Instance *c) {
    if (initial_states(c) || update(c)) return ERROR;
    c->mode = EVENT;
    return OK;
}

/* One pass of the event iteration: needs another pass if a reset fired; terminate at the stop time. */
static Status event_update(Instance *c, int *again, int *values_changed, int *time_defined, double *next,
                           int *terminate) {
    int fired = 0;
    *terminate = stop_reached(c);
    if (*terminate) {
        logf_(c, OK, "t = %.17g: the stop parameter's time: termination requested", c->time);
        *again = *values_changed = *time_defined = 0;
        *next = 0.0;
        return OK;
    }
    if (state_events(c, &fired)) return ERROR;
    *again = fired;
    *values_changed = fired;
    *next = next_time_event(c);
    *time_defined = isfinite(*next) ? 1 : 0;
    return OK;
}

#define INST ((Instance *)instance)

#if FMI_VERSION == 2
/* ====================================================================== FMI 2.0 */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component instance, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    INST->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)resources; (void)visible;
    if (type != fmi2ModelExchange) return NULL;
    c = instantiate(name, guid, logging);
    if (c) c->cb = functions;
    return c;
}

void fmi2FreeInstance(fmi2Component instance) { free_instance(INST); }

fmi2Status fmi2SetupExperiment(fmi2Component instance, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tol_defined; (void)tol;
    INST->time = start;
    INST->stop_defined = stop_defined ? 1 : 0;
    INST->stop_time = stop;
    changed(INST);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component instance) {
    INST->mode = INITIALIZATION;
    changed(INST);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component instance) { return exit_initialization(INST); }

fmi2Status fmi2Terminate(fmi2Component instance) {
    INST->mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component instance) {
    reset_instance(INST);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    return get_real(INST, vr, n, v);
}

fmi2Status fmi2SetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    return set_real(INST, vr, n, v);
}

#define FMI2_NO_VARIABLES(kind, type)                                                              \
    fmi2Status fmi2Get##kind(fmi2Component instance, const fmi2ValueReference vr[], size_t n, type v[]) { \
        (void)vr; (void)v;                                                                         \
        return n ? fmi2Error : fmi2OK;                                                             \
    }                                                                                              \
    fmi2Status fmi2Set##kind(fmi2Component instance, const fmi2ValueReference vr[], size_t n, const type v[]) { \
        (void)vr; (void)v;                                                                         \
        return n ? fmi2Error : fmi2OK;                                                             \
    }
FMI2_NO_VARIABLES(Integer, fmi2Integer)
FMI2_NO_VARIABLES(Boolean, fmi2Boolean)
FMI2_NO_VARIABLES(String, fmi2String)

fmi2Status fmi2GetFMUstate(fmi2Component instance, fmi2FMUstate *s) { (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component instance, fmi2FMUstate s) { (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component instance, fmi2FMUstate *s) { (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component instance, fmi2FMUstate s, size_t *n) { (void)s; (void)n; return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component instance, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s; (void)b; (void)n;
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component instance, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)s; (void)b; (void)n;
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component instance, const fmi2ValueReference unknown[], size_t nu,
                                        const fmi2ValueReference known[], size_t nk, const fmi2Real seed[],
                                        fmi2Real out[]) {
    return directional(INST, unknown, nu, known, nk, seed, out);
}

fmi2Status fmi2EnterEventMode(fmi2Component instance) {
    INST->mode = EVENT;
    INST->resets = 0;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component instance, fmi2EventInfo *info) {
    int again, values, defined, terminate;
    double next;
    if (event_update(INST, &again, &values, &defined, &next, &terminate) != OK) return fmi2Error;
    info->newDiscreteStatesNeeded = again;
    info->terminateSimulation = terminate ? fmi2True : fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = values;
    info->nextEventTimeDefined = defined;
    info->nextEventTime = defined ? next : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component instance) {
    INST->mode = CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component instance, fmi2Boolean no_set, fmi2Boolean *enter_event,
                                       fmi2Boolean *terminate) {
    (void)no_set;
    *enter_event = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component instance, fmi2Real t) {
    INST->time = t;
    changed(INST);
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component instance, const fmi2Real x[], size_t nx) {
    memcpy(INST->x, x, nx * sizeof(double));
    changed(INST);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component instance, fmi2Real dx[], size_t nx) {
    if (update(INST)) return fmi2Error;
    memcpy(dx, INST->dx, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component instance, fmi2Real z[], size_t nz) {
    if (update(INST)) return fmi2Error;
    memcpy(z, INST->z, nz * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component instance, fmi2Real x[], size_t nx) {
    if (update(INST)) return fmi2Error;
    memcpy(x, INST->x, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component instance, fmi2Real x[], size_t nx) {
    (void)instance;
    memcpy(x, X_NOMINAL, nx * sizeof(double));
    return fmi2OK;
}

/* Co-Simulation: not provided (Model Exchange only) */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    return fmi2Error;
}
fmi2Status fmi2DoStep(fmi2Component instance, fmi2Real t, fmi2Real h, fmi2Boolean no_set) {
    (void)t; (void)h; (void)no_set;
    return fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component instance) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Status *v) { (void)s; (void)v; return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Real *v) { (void)s; (void)v; return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Integer *v) { (void)s; (void)v; return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Boolean *v) { (void)s; (void)v; return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component instance, const fmi2StatusKind s, fmi2String *v) { (void)s; (void)v; return fmi2Error; }

#else
/* ====================================================================== FMI 3.0 */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n, const fmi3String cats[]) {
    (void)n; (void)cats;
    INST->logging = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    Instance *c;
    (void)resources; (void)visible;
    c = instantiate(name, token, logging);
    if (c) c->env = env, c->log = log;
    return c;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String a, fmi3String b, fmi3String c, fmi3Boolean d, fmi3Boolean e,
                                         fmi3Boolean f, fmi3Boolean g, const fmi3ValueReference h[], size_t i,
                                         fmi3InstanceEnvironment j, fmi3LogMessageCallback k,
                                         fmi3IntermediateUpdateCallback l) {
    (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g; (void)h; (void)i; (void)j; (void)k; (void)l;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String a, fmi3String b, fmi3String c, fmi3Boolean d,
                                               fmi3Boolean e, fmi3InstanceEnvironment f, fmi3LogMessageCallback g,
                                               fmi3ClockUpdateCallback h, fmi3LockPreemptionCallback i,
                                               fmi3UnlockPreemptionCallback j) {
    (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g; (void)h; (void)i; (void)j;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free_instance(INST); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tol_defined, fmi3Float64 tol,
                                       fmi3Float64 start, fmi3Boolean stop_defined, fmi3Float64 stop) {
    (void)tol_defined; (void)tol;
    INST->time = start;
    INST->stop_defined = stop_defined ? 1 : 0;
    INST->stop_time = stop;
    INST->mode = INITIALIZATION;
    changed(INST);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) { return exit_initialization(INST); }

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INST->mode = EVENT;
    INST->resets = 0;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INST->mode = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    reset_instance(INST);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    (void)nv;
    return get_real(INST, vr, n, v);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[],
                          size_t nv) {
    (void)nv;
    return set_real(INST, vr, n, v);
}

#define FMI3_NO_VARIABLES(kind, type)                                                                        \
    fmi3Status fmi3Get##kind(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, type v[], size_t nv) { \
        (void)instance; (void)vr; (void)v; (void)nv;                                                         \
        return n ? fmi3Error : fmi3OK;                                                                       \
    }                                                                                                        \
    fmi3Status fmi3Set##kind(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const type v[],   \
                             size_t nv) {                                                                    \
        (void)instance; (void)vr; (void)v; (void)nv;                                                         \
        return n ? fmi3Error : fmi3OK;                                                                       \
    }
FMI3_NO_VARIABLES(Float32, fmi3Float32)
FMI3_NO_VARIABLES(Int8, fmi3Int8)
FMI3_NO_VARIABLES(UInt8, fmi3UInt8)
FMI3_NO_VARIABLES(Int16, fmi3Int16)
FMI3_NO_VARIABLES(UInt16, fmi3UInt16)
FMI3_NO_VARIABLES(Int32, fmi3Int32)
FMI3_NO_VARIABLES(UInt32, fmi3UInt32)
FMI3_NO_VARIABLES(Int64, fmi3Int64)
FMI3_NO_VARIABLES(UInt64, fmi3UInt64)
FMI3_NO_VARIABLES(Boolean, fmi3Boolean)
FMI3_NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, size_t sizes[],
                         fmi3Binary v[], size_t nv) {
    (void)instance; (void)vr; (void)sizes; (void)v; (void)nv;
    return n ? fmi3Error : fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const size_t sizes[],
                         const fmi3Binary v[], size_t nv) {
    (void)instance; (void)vr; (void)sizes; (void)v; (void)nv;
    return n ? fmi3Error : fmi3OK;
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Clock v[]) {
    (void)instance; (void)vr; (void)v;
    return n ? fmi3Error : fmi3OK;
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Clock v[]) {
    (void)instance; (void)vr; (void)v;
    return n ? fmi3Error : fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)instance; (void)vr; (void)n;
    return fmi3Error;
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference a, size_t b[],
                                       fmi3ValueReference c[], size_t d[], fmi3DependencyKind e[], size_t f) {
    (void)instance; (void)a; (void)b; (void)c; (void)d; (void)e; (void)f;
    return fmi3Error;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *s) { (void)instance; (void)s; return fmi3Error; }
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState s) { (void)instance; (void)s; return fmi3Error; }
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *s) { (void)instance; (void)s; return fmi3Error; }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState s, size_t *n) {
    (void)instance; (void)s; (void)n;
    return fmi3Error;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState s, fmi3Byte b[], size_t n) {
    (void)instance; (void)s; (void)b; (void)n;
    return fmi3Error;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte b[], size_t n, fmi3FMUState *s) {
    (void)instance; (void)s; (void)b; (void)n;
    return fmi3Error;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nu,
                                        const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[],
                                        size_t ns, fmi3Float64 out[], size_t no) {
    (void)ns; (void)no;
    return directional(INST, unknowns, nu, knowns, nk, seed, out);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference a[], size_t b,
                                    const fmi3ValueReference c[], size_t d, const fmi3Float64 e[], size_t f,
                                    fmi3Float64 g[], size_t h) {
    (void)instance; (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g; (void)h;
    return fmi3Error;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { (void)instance; return fmi3Error; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { (void)instance; return fmi3Error; }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference a[], size_t b, fmi3Float64 c[],
                                  fmi3IntervalQualifier d[]) {
    (void)instance; (void)a; (void)b; (void)c; (void)d;
    return fmi3Error;
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference a[], size_t b, fmi3UInt64 c[],
                                   fmi3UInt64 d[], fmi3IntervalQualifier e[]) {
    (void)instance; (void)a; (void)b; (void)c; (void)d; (void)e;
    return fmi3Error;
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference a[], size_t b, fmi3Float64 c[]) {
    (void)instance; (void)a; (void)b; (void)c;
    return fmi3Error;
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference a[], size_t b, fmi3UInt64 c[],
                                fmi3UInt64 d[]) {
    (void)instance; (void)a; (void)b; (void)c; (void)d;
    return fmi3Error;
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference a[], size_t b,
                                  const fmi3Float64 c[]) {
    (void)instance; (void)a; (void)b; (void)c;
    return fmi3Error;
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference a[], size_t b,
                                   const fmi3UInt64 c[], const fmi3UInt64 d[]) {
    (void)instance; (void)a; (void)b; (void)c; (void)d;
    return fmi3Error;
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference a[], size_t b, const fmi3Float64 c[]) {
    (void)instance; (void)a; (void)b; (void)c;
    return fmi3Error;
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference a[], size_t b, const fmi3UInt64 c[],
                                const fmi3UInt64 d[]) {
    (void)instance; (void)a; (void)b; (void)c; (void)d;
    return fmi3Error;
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { (void)instance; return fmi3OK; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *again, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals_changed, fmi3Boolean *values_changed,
                                    fmi3Boolean *time_defined, fmi3Float64 *next) {
    int a, v, d, stop;
    double t;
    if (event_update(INST, &a, &v, &d, &t, &stop) != OK) return fmi3Error;
    *again = a;
    *terminate = stop ? fmi3True : fmi3False;
    *nominals_changed = fmi3False;
    *values_changed = v;
    *time_defined = d;
    *next = d ? t : 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INST->mode = CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean no_set, fmi3Boolean *enter_event,
                                       fmi3Boolean *terminate) {
    (void)instance; (void)no_set;
    *enter_event = fmi3False;
    *terminate = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 t) {
    INST->time = t;
    changed(INST);
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    memcpy(INST->x, x, nx * sizeof(double));
    changed(INST);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t nx) {
    if (update(INST)) return fmi3Error;
    memcpy(dx, INST->dx, nx * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t nz) {
    if (update(INST)) return fmi3Error;
    memcpy(z, INST->z, nz * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    if (update(INST)) return fmi3Error;
    memcpy(x, INST->x, nx * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    (void)instance;
    memcpy(x, X_NOMINAL, nx * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)instance;
    *n = NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)instance;
    *n = NX;
    return fmi3OK;
}

/* Co-Simulation and Scheduled Execution: not provided (Model Exchange only) */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { (void)instance; return fmi3Error; }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference a[], size_t b, const fmi3Int32 c[],
                                    fmi3Float64 d[], size_t e) {
    (void)instance; (void)a; (void)b; (void)c; (void)d; (void)e;
    return fmi3Error;
}
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 a, fmi3Float64 b, fmi3Boolean c, fmi3Boolean *d,
                      fmi3Boolean *e, fmi3Boolean *f, fmi3Float64 *g) {
    (void)instance; (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g;
    return fmi3Error;
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference a, fmi3Float64 b) {
    (void)instance; (void)a; (void)b;
    return fmi3Error;
}
#endif
