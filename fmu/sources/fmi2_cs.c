/* FMI 2.0 co-simulation interface of the fomuav-link plant (one vehicle per instance).
 *
 * Compile-time defines (fmu/build.py passes them):
 *   FOMUAV_GUID           the guid of the modelDescription (checked at instantiation)
 *   FOMUAV_FIXED_ALPHA    optional: the order is a constant (integer-order variant)
 *
 * Time: the plant takes a whole number of internal steps h per communication
 * step; doStep(t_c, H) requires H = N h (relative tolerance 1e-9) and t_c = j h
 * with j the plant's own step index (so the master's currentCommunicationPoint,
 * not a running sum, indexes time). Anything else is fmi2Error with a logged reason.
 * FMU states are serialised instances: get/set/serialise/de-serialise share one path.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "buffer.h"
#include "fmi2Functions.h"
#include "plant_model.h"

#ifndef FOMUAV_GUID
#error "FOMUAV_GUID must be defined (fmu/build.py passes it)"
#endif

#define STEP_RTOL 1e-9
#define STATE_MAGIC "FOMUAVS1"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } Mode;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    Mode mode;
    double start_time, stop_time;
    Plant plant;
    char msg[768];
} Instance;

typedef struct {
    size_t size;
    unsigned char *data;
} State;

static void log_msg(Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    if (!c || !c->cb.logger) return;
    if (status < fmi2Error && !c->logging) return; /* errors are always reported */
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    for (char *s = text; *s; s++)
        if (*s == '%') *s = ' '; /* the master may treat the message as a format string */
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, text);
}

static fmi2Status error(Instance *c, const char *fmt, ...) {
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    log_msg(c, fmi2Error, "logStatusError", "%s", text);
    return fmi2Error;
}

/* ------------------------------------------------------------------ inquiry and lifecycle */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]) {
    Instance *c = (Instance *)comp;
    (void)n;
    (void)categories;
    if (!c) return fmi2Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    const char *name = instanceName ? instanceName : "?";
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "this FMU supports co-simulation only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, FOMUAV_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "guid mismatch: the modelDescription does not belong to this binary");
        return NULL;
    }
    Instance *c = (Instance *)fomuav_alloc(functions, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *functions;
    snprintf(c->name, sizeof c->name, "%s", name);
    c->logging = loggingOn ? 1 : 0;
    c->mode = ST_INSTANTIATED;
    plant_defaults(&c->plant);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return;
    plant_free(&c->plant, &c->cb);
    fmi2CallbackFunctions cb = c->cb;
    fomuav_free(&cb, c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    if (!c) return fmi2Error;
    if (c->mode != ST_INSTANTIATED) return error(c, "fmi2SetupExperiment: only allowed after instantiation");
    if (startTime != 0.0)
        return error(c, "fmi2SetupExperiment: startTime must be 0 (the fractional memory starts at t = 0), got %g",
                     startTime);
    c->start_time = startTime;
    c->stop_time = stopTimeDefined ? stopTime : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->mode != ST_INSTANTIATED) return error(c, "fmi2EnterInitializationMode: only allowed after instantiation");
    c->mode = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->mode != ST_INIT) return error(c, "fmi2ExitInitializationMode: not in initialization mode");
    if (plant_start(&c->plant, &c->cb, c->stop_time - c->start_time, c->msg, sizeof c->msg)) {
        c->mode = ST_ERROR;
        return error(c, "initialization failed: %s", c->msg);
    }
    c->mode = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    c->mode = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    plant_free(&c->plant, &c->cb);
    plant_defaults(&c->plant);
    c->start_time = c->stop_time = 0.0;
    c->mode = ST_INSTANTIATED;
    return fmi2OK;
}

/* ------------------------------------------------------------------ getters and setters */

static int is_input(fmi2ValueReference vr) { return vr == VR_U_C_X || vr == VR_U_C_Y || vr == VR_U_C_Z; }

static int is_output_real(fmi2ValueReference vr) {
    return vr == VR_X || vr == VR_Y || vr == VR_Z || vr == VR_VX || vr == VR_VY || vr == VR_VZ || vr == VR_M_TRUE ||
           vr == VR_U_X || vr == VR_U_Y || vr == VR_U_Z;
}

/* The port value of a stored NEU value (FOMUAV_NED: the vertical ports are "down", their sign
   flipped at the boundary; exact, the model itself stays NEU). Parameters are never flipped. */
static double port_value(fmi2ValueReference vr, double v) {
#ifdef FOMUAV_NED
    if (vr == VR_U_C_Z || vr == VR_Z || vr == VR_VZ || vr == VR_U_Z) return -v;
#else
    (void)vr;
#endif
    return v;
}

static int is_output_bool(fmi2ValueReference vr) {
    return vr == VR_SATURATED_X || vr == VR_SATURATED_Y || vr == VR_SATURATED_Z;
}

static fmi2Status check_get(Instance *c, const char *fn, size_t nvr, size_t max, const fmi2ValueReference vr[]) {
    if (!c) return fmi2Error;
    if (c->mode == ST_ERROR) return error(c, "%s: the instance is in an error state", fn);
    for (size_t k = 0; k < nvr; k++)
        if (vr[k] >= max) return error(c, "%s: unknown value reference %u", fn, (unsigned)vr[k]);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    if (check_get(c, "fmi2GetReal", nvr, N_REAL, vr) != fmi2OK) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) value[k] = port_value(vr[k], c->plant.r[vr[k]]);
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    if (check_get(c, "fmi2GetInteger", nvr, N_INTEGER, vr) != fmi2OK) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) value[k] = c->plant.i[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    if (check_get(c, "fmi2GetBoolean", nvr, N_BOOLEAN, vr) != fmi2OK) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) value[k] = c->plant.b[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *c = (Instance *)comp;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return error(c, "fmi2GetString: this FMU has no string variables (value reference %u)", (unsigned)vr[0]);
}

/* 0: allowed; otherwise logs why not */
static int check_set(Instance *c, const char *fn, fmi2ValueReference vr, size_t max, int input, int output) {
    if (vr >= max) {
        error(c, "%s: unknown value reference %u", fn, (unsigned)vr);
        return 1;
    }
    if (output) {
        error(c, "%s: value reference %u is an output and cannot be set", fn, (unsigned)vr);
        return 1;
    }
    if (!input && !(c->mode == ST_INSTANTIATED || c->mode == ST_INIT)) {
        error(c, "%s: value reference %u is a fixed parameter; set it before fmi2ExitInitializationMode", fn,
              (unsigned)vr);
        return 1;
    }
    if (c->mode == ST_ERROR || c->mode == ST_TERMINATED) {
        error(c, "%s: the instance is terminated or in an error state", fn);
        return 1;
    }
    return 0;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) {
        if (check_set(c, "fmi2SetReal", vr[k], N_REAL, is_input(vr[k]), is_output_real(vr[k]))) return fmi2Error;
#ifdef FOMUAV_FIXED_ALPHA
        if (vr[k] == VR_ALPHA) return error(c, "fmi2SetReal: the order of this FMU is fixed");
#endif
        if (is_input(vr[k]) && !isfinite(value[k]))
            return error(c, "fmi2SetReal: input value reference %u must be finite, got %g", (unsigned)vr[k], value[k]);
        c->plant.r[vr[k]] = port_value(vr[k], value[k]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) {
        if (check_set(c, "fmi2SetInteger", vr[k], N_INTEGER, 0, 0)) return fmi2Error;
        c->plant.i[vr[k]] = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) {
        if (check_set(c, "fmi2SetBoolean", vr[k], N_BOOLEAN, 0, is_output_bool(vr[k]))) return fmi2Error;
        c->plant.b[vr[k]] = value[k] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *c = (Instance *)comp;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return error(c, "fmi2SetString: this FMU has no string variables (value reference %u)", (unsigned)vr[0]);
}

/* ------------------------------------------------------------------ FMU states */

static void write_instance(const Instance *c, Writer *w) {
    char guid[64] = {0};
    snprintf(guid, sizeof guid, "%s", FOMUAV_GUID);
    w_bytes(w, STATE_MAGIC, 8);
    w_bytes(w, guid, sizeof guid);
    w_long(w, (long)c->mode);
    w_doubles(w, &c->start_time, 1);
    w_doubles(w, &c->stop_time, 1);
    plant_write(&c->plant, w);
}

static fmi2Status read_instance(Instance *c, const unsigned char *data, size_t size) {
    Reader r = {data, size, 0, 0};
    char magic[8], guid[64], want[64] = {0};
    snprintf(want, sizeof want, "%s", FOMUAV_GUID);
    r_bytes(&r, magic, 8);
    r_bytes(&r, guid, sizeof guid);
    if (r.failed || memcmp(magic, STATE_MAGIC, 8) != 0 || memcmp(guid, want, sizeof want) != 0)
        return error(c, "FMU state: not a state of this FMU (magic or guid differ, %zu bytes)", size);
    long mode = r_long(&r);
    double start, stop;
    r_doubles(&r, &start, 1);
    r_doubles(&r, &stop, 1);
    if (r.failed || mode < ST_INSTANTIATED || mode > ST_TERMINATED) return error(c, "FMU state: bad header");
    Plant restored;
    memset(&restored, 0, sizeof restored);
    if (plant_read(&restored, &c->cb, &r, c->msg, sizeof c->msg)) return error(c, "%s", c->msg);
    if (r.pos != r.size) {
        plant_free(&restored, &c->cb);
        return error(c, "FMU state: %zu trailing bytes", r.size - r.pos);
    }
    plant_free(&c->plant, &c->cb);
    c->plant = restored;
    c->mode = (Mode)mode;
    c->start_time = start;
    c->stop_time = stop;
    return fmi2OK;
}

static State *new_state(Instance *c, const unsigned char *data, size_t size) {
    State *s = (State *)fomuav_alloc(&c->cb, sizeof(State));
    if (!s) return NULL;
    s->data = (unsigned char *)fomuav_alloc(&c->cb, size);
    if (!s->data) {
        fomuav_free(&c->cb, s);
        return NULL;
    }
    memcpy(s->data, data, size);
    s->size = size;
    return s;
}

static void free_state(Instance *c, State *s) {
    if (!s) return;
    fomuav_free(&c->cb, s->data);
    fomuav_free(&c->cb, s);
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    if (!c || !FMUstate) return fmi2Error;
    if (c->mode == ST_ERROR) return error(c, "fmi2GetFMUstate: the instance is in an error state");
    Writer w = {&c->cb, 0, 0, 0, 0};
    write_instance(c, &w);
    if (w.failed) {
        fomuav_free(&c->cb, w.data);
        return error(c, "fmi2GetFMUstate: out of memory");
    }
    if (*FMUstate) { /* re-use: overwrite */
        State *old = (State *)*FMUstate;
        free_state(c, old);
    }
    State *s = (State *)fomuav_alloc(&c->cb, sizeof(State));
    if (!s) {
        fomuav_free(&c->cb, w.data);
        return error(c, "fmi2GetFMUstate: out of memory");
    }
    s->data = w.data; /* take the buffer */
    s->size = w.size;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (!FMUstate) return error(c, "fmi2SetFMUstate: null state");
    State *s = (State *)FMUstate;
    return read_instance(c, s->data, s->size);
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    if (!c || !FMUstate) return fmi2Error;
    free_state(c, (State *)*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    Instance *c = (Instance *)comp;
    if (!c || !FMUstate || !size) return fmi2Error;
    *size = ((State *)FMUstate)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *c = (Instance *)comp;
    if (!c || !FMUstate) return fmi2Error;
    State *s = (State *)FMUstate;
    if (size < s->size) return error(c, "fmi2SerializeFMUstate: buffer of %zu bytes, need %zu", size, s->size);
    memcpy(serializedState, s->data, s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    if (!c || !FMUstate) return fmi2Error;
    const unsigned char *data = (const unsigned char *)serializedState;
    /* validate by restoring into a scratch instance */
    Instance *scratch = (Instance *)fomuav_alloc(&c->cb, sizeof(Instance));
    if (!scratch) return error(c, "fmi2DeSerializeFMUstate: out of memory");
    *scratch = *c;
    memset(&scratch->plant, 0, sizeof scratch->plant);
    fmi2Status st = read_instance(scratch, data, size);
    plant_free(&scratch->plant, &c->cb);
    fomuav_free(&c->cb, scratch);
    if (st != fmi2OK) return error(c, "fmi2DeSerializeFMUstate: invalid serialised state (%zu bytes)", size);
    State *s = new_state(c, data, size);
    if (!s) return error(c, "fmi2DeSerializeFMUstate: out of memory");
    if (*FMUstate) free_state(c, (State *)*FMUstate);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return error((Instance *)comp, "fmi2GetDirectionalDerivative: not provided");
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return error((Instance *)comp, "fmi2SetRealInputDerivatives: inputs are held constant (no derivatives)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return error((Instance *)comp, "fmi2GetRealOutputDerivatives: not provided");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (c->mode != ST_STEP) return error(c, "fmi2DoStep: not initialised (call fmi2ExitInitializationMode first)");
    double h = c->plant.r[VR_H];
    double ratio = communicationStepSize / h;
    double nsub = nearbyint(ratio);
    if (!(communicationStepSize > 0.0) || nsub < 1.0 || fabs(ratio - nsub) > STEP_RTOL * fmax(1.0, ratio))
        return error(c,
                     "fmi2DoStep: communication step %.17g s is not a whole number of internal steps h = %.17g s "
                     "(ratio %.17g)",
                     communicationStepSize, h, ratio);
    double index = currentCommunicationPoint / h;
    double j0 = nearbyint(index);
    if (fabs(index - j0) > STEP_RTOL * fmax(1.0, index))
        return error(c, "fmi2DoStep: communication point %.17g s is not on the internal grid h = %.17g s",
                     currentCommunicationPoint, h);
    if ((long)j0 != c->plant.j)
        return error(c,
                     "fmi2DoStep: communication point %.17g s is internal step %.0f but the FMU is at step %ld "
                     "(t = %.17g s); restore a state with fmi2SetFMUstate to go back",
                     currentCommunicationPoint, j0, c->plant.j, (double)c->plant.j * h);
    if (plant_advance(&c->plant, &c->cb, (long)nsub, c->msg, sizeof c->msg)) {
        c->mode = ST_ERROR;
        return error(c, "fmi2DoStep: %s", c->msg);
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    return error((Instance *)comp, "fmi2CancelStep: doStep is synchronous; nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)comp, (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)comp;
    if (c && s == fmi2LastSuccessfulTime && value) {
        *value = (double)c->plant.j * c->plant.r[VR_H];
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    (void)comp, (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)comp, (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)comp, (void)s, (void)value;
    return fmi2Discard;
}
