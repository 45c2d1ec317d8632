/* QuadrotorUAVPlant: an integer-order rigid-body quadrotor as an FMI 2.0 co-simulation FMU.
 *
 * A second plant of our own, to make swapping meaningful (fmu/quadrotor.py, docs/fmu-swap.md).
 * It offers only the minimal contract (u_c_x..z in, x y z out) plus what a rigid body has:
 * physical velocity, mass, rotor force, tilt and thrust; none of the fractional plant's
 * parameters but the airframe mass, gravity and the initial position.
 *
 * Model (NEU, z up; yaw held at 0; state p, v, tilt angles tx, ty and rates, thrust T):
 *   the commanded force u_c gives the wanted thrust axis b_d = u_c / |u_c|, the wanted tilts
 *   tx_d = atan2(b_d.x, max(b_d.z, 0)), ty_d = asin(b_d.y), each limited to max_tilt, and the
 *   thrust T_cmd = clamp(u_c . b, 0, max_thrust) along the current axis b (rotors push only);
 *   attitude loop (PD, closed-loop natural frequency att_omega, damping att_zeta):
 *     tx'' = att_omega^2 (tx_d - tx) - 2 att_zeta att_omega tx'    (ty alike)
 *   rotor lag:  T' = (T_cmd - T) / tau_rotor
 *   thrust axis b = (sin tx cos ty, sin ty, cos tx cos ty), rotor force F = T b
 *   translation: p' = v,  m v' = F - drag v - m g e3
 * Integrated with classical Runge-Kutta 4 at the internal step h, u_c held over a
 * communication step (a whole number of h, as the fractional FMU). Starts at hover
 * (T = m g, level) at x0. States: get/set/serialise (the struct is plain data).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef FOMUAV_GUID
#error "FOMUAV_GUID must be defined (fmu/quadrotor.py passes it)"
#endif

/* value references (fmu/quadrotor.py renders the modelDescription from the same table) */
enum {
    U_C_X, U_C_Y, U_C_Z, X, Y, Z, VEL_X, VEL_Y, VEL_Z, M_TRUE, U_X, U_Y, U_Z, TILT_X, TILT_Y, THRUST,
    M_U, G, X0_X, X0_Y, X0_Z, H, TAU_ROTOR, ATT_OMEGA, ATT_ZETA, DRAG, MAX_THRUST, MAX_TILT, N_REAL
};
#define N_STATE 11 /* p(3) v(3) tx ty tx' ty' T */
#define STEP_RTOL 1e-9
#define MAGIC "FOMUAVQ1"

static const double STARTS[N_REAL] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                      1.5, 9.81, 0, 0, 0, 0.001, 0.03, 25.0, 0.7, 0.1, 45.0, 0.6};

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } Mode;

typedef struct {
    char magic[8];
    char guid[64];
    Mode mode;
    double r[N_REAL];
    double s[N_STATE];
    long j; /* internal step index */
} Data;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    Data d;
} Instance;

static fmi2Status error(Instance *c, const char *fmt, ...) {
    if (!c) return fmi2Error;
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    for (char *p = text; *p; p++)
        if (*p == '%') *p = ' ';
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", text);
    return fmi2Error;
}

/* ------------------------------------------------------------------ the model */

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

static void derivative(const double *r, const double *s, double *ds) {
    double ux = r[U_C_X], uy = r[U_C_Y], uz = r[U_C_Z];
    double n = sqrt(ux * ux + uy * uy + uz * uz);
    double txd = 0.0, tyd = 0.0;
    if (n > 1e-9) { /* the wanted thrust axis; rotors push up only: uz <= 0 gives the largest tilt */
        txd = atan2(ux / n, fmax(uz / n, 1e-9));
        tyd = asin(clamp(uy / n, -1.0, 1.0));
    }
    txd = clamp(txd, -r[MAX_TILT], r[MAX_TILT]);
    tyd = clamp(tyd, -r[MAX_TILT], r[MAX_TILT]);
    double w = r[ATT_OMEGA], z = r[ATT_ZETA], m = r[M_U];
    double tx = s[6], ty = s[7], T = s[10];
    double b[3] = {sin(tx) * cos(ty), sin(ty), cos(tx) * cos(ty)};
    /* thrust: the commanded force along the current thrust axis, 0 .. max_thrust */
    double tcmd = clamp(ux * b[0] + uy * b[1] + uz * b[2], 0.0, r[MAX_THRUST]);
    for (int k = 0; k < 3; k++) {
        ds[k] = s[3 + k];
        ds[3 + k] = (T * b[k] - r[DRAG] * s[3 + k]) / m - (k == 2 ? r[G] : 0.0);
    }
    ds[6] = s[8];
    ds[7] = s[9];
    ds[8] = w * w * (txd - tx) - 2.0 * z * w * s[8];
    ds[9] = w * w * (tyd - ty) - 2.0 * z * w * s[9];
    ds[10] = (tcmd - T) / r[TAU_ROTOR];
}

static void rk4(const double *r, double *s, double h) {
    double k1[N_STATE], k2[N_STATE], k3[N_STATE], k4[N_STATE], t[N_STATE];
    derivative(r, s, k1);
    for (int i = 0; i < N_STATE; i++) t[i] = s[i] + 0.5 * h * k1[i];
    derivative(r, t, k2);
    for (int i = 0; i < N_STATE; i++) t[i] = s[i] + 0.5 * h * k2[i];
    derivative(r, t, k3);
    for (int i = 0; i < N_STATE; i++) t[i] = s[i] + h * k3[i];
    derivative(r, t, k4);
    for (int i = 0; i < N_STATE; i++) s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

static void outputs(Data *d) {
    double *r = d->r, *s = d->s;
    for (int k = 0; k < 3; k++) {
        r[X + k] = s[k];
        r[VEL_X + k] = s[3 + k];
    }
    double tx = s[6], ty = s[7], T = s[10];
    r[U_X] = T * sin(tx) * cos(ty);
    r[U_Y] = T * sin(ty);
    r[U_Z] = T * cos(tx) * cos(ty);
    r[TILT_X] = tx;
    r[TILT_Y] = ty;
    r[THRUST] = T;
    r[M_TRUE] = r[M_U];
}

static const char *start(Data *d) {
    double *r = d->r;
    if (!(r[M_U] > 0.0)) return "m_u must be > 0";
    if (!(r[H] > 0.0)) return "h must be > 0";
    if (!(r[TAU_ROTOR] > 0.0) || !(r[ATT_OMEGA] > 0.0) || !(r[ATT_ZETA] > 0.0)) return "tau_rotor, att_omega, att_zeta must be > 0";
    if (!(r[MAX_THRUST] > 0.0) || !(r[MAX_TILT] > 0.0) || !(r[DRAG] >= 0.0)) return "max_thrust, max_tilt > 0 and drag >= 0 needed";
    memset(d->s, 0, sizeof d->s);
    d->s[0] = r[X0_X];
    d->s[1] = r[X0_Y];
    d->s[2] = r[X0_Z];
    d->s[10] = r[M_U] * r[G]; /* hover */
    d->j = 0;
    outputs(d);
    return NULL;
}

/* ------------------------------------------------------------------ FMI 2.0 */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n, (void)cats;
    if (!comp) return fmi2Error;
    ((Instance *)comp)->logging = on ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources, (void)visible;
    if (!cb || !cb->allocateMemory || !cb->freeMemory) return NULL;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, FOMUAV_GUID) != 0) {
        if (cb->logger)
            cb->logger(cb->componentEnvironment, name ? name : "?", fmi2Error, "logStatusError",
                       "co-simulation only, and the guid must match the binary");
        return NULL;
    }
    Instance *c = (Instance *)cb->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "?");
    c->logging = logging ? 1 : 0;
    memcpy(c->d.magic, MAGIC, 8);
    snprintf(c->d.guid, sizeof c->d.guid, "%s", FOMUAV_GUID);
    c->d.mode = ST_INSTANTIATED;
    memcpy(c->d.r, STARTS, sizeof STARTS);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (c) c->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real stop) {
    (void)tolDef, (void)tol, (void)stopDef, (void)stop;
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (t0 != 0.0) return error(c, "fmi2SetupExperiment: startTime must be 0, got %g", t0);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    c->d.mode = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    const char *why = start(&c->d);
    if (why) {
        c->d.mode = ST_ERROR;
        return error(c, "initialization failed: %s", why);
    }
    c->d.mode = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    if (!comp) return fmi2Error;
    ((Instance *)comp)->d.mode = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    memcpy(c->d.r, STARTS, sizeof STARTS);
    memset(c->d.s, 0, sizeof c->d.s);
    c->d.j = 0;
    c->d.mode = ST_INSTANTIATED;
    return fmi2OK;
}

static int is_output(fmi2ValueReference vr) { return vr >= X && vr <= THRUST; }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REAL) return error(c, "fmi2GetReal: unknown value reference %u", (unsigned)vr[k]);
        v[k] = c->d.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REAL) return error(c, "fmi2SetReal: unknown value reference %u", (unsigned)vr[k]);
        if (is_output(vr[k])) return error(c, "fmi2SetReal: value reference %u is an output", (unsigned)vr[k]);
        if (vr[k] > U_C_Z && c->d.mode == ST_STEP)
            return error(c, "fmi2SetReal: parameter %u is fixed after initialization", (unsigned)vr[k]);
        if (!isfinite(v[k])) return error(c, "fmi2SetReal: value reference %u must be finite", (unsigned)vr[k]);
        c->d.r[vr[k]] = v[k];
    }
    return fmi2OK;
}

#define NO_VARS(NAME, T, CONST)                                                                                  \
    fmi2Status NAME(fmi2Component comp, const fmi2ValueReference vr[], size_t n, CONST T v[]) {                  \
        (void)vr, (void)v;                                                                                       \
        return n ? error((Instance *)comp, #NAME ": this FMU has no variables of this type") : fmi2OK;           \
    }
NO_VARS(fmi2GetInteger, fmi2Integer, )
NO_VARS(fmi2GetBoolean, fmi2Boolean, )
NO_VARS(fmi2GetString, fmi2String, )
NO_VARS(fmi2SetInteger, fmi2Integer, const)
NO_VARS(fmi2SetBoolean, fmi2Boolean, const)
NO_VARS(fmi2SetString, fmi2String, const)

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    if (!c || !state) return fmi2Error;
    Data *d = *state ? (Data *)*state : (Data *)c->cb.allocateMemory(1, sizeof(Data));
    if (!d) return error(c, "fmi2GetFMUstate: out of memory");
    *d = c->d;
    *state = d;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    Instance *c = (Instance *)comp;
    if (!c || !state) return fmi2Error;
    c->d = *(Data *)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    if (!c || !state) return fmi2Error;
    if (*state) c->cb.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    (void)state;
    if (!comp || !size) return fmi2Error;
    *size = sizeof(Data);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte out[], size_t size) {
    Instance *c = (Instance *)comp;
    if (!c || !state) return fmi2Error;
    if (size < sizeof(Data)) return error(c, "fmi2SerializeFMUstate: buffer too small");
    memcpy(out, state, sizeof(Data));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte in[], size_t size, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    if (!c || !state) return fmi2Error;
    Data tmp;
    if (size != sizeof(Data)) return error(c, "fmi2DeSerializeFMUstate: %zu bytes, expected %zu", size, sizeof(Data));
    memcpy(&tmp, in, sizeof(Data));
    if (memcmp(tmp.magic, MAGIC, 8) != 0 || strncmp(tmp.guid, FOMUAV_GUID, sizeof tmp.guid) != 0)
        return error(c, "fmi2DeSerializeFMUstate: not a state of this FMU");
    Data *d = *state ? (Data *)*state : (Data *)c->cb.allocateMemory(1, sizeof(Data));
    if (!d) return error(c, "fmi2DeSerializeFMUstate: out of memory");
    *d = tmp;
    *state = d;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]) {
    (void)u, (void)nu, (void)k, (void)nk, (void)dk, (void)du;
    return error((Instance *)comp, "fmi2GetDirectionalDerivative: not provided");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr, (void)n, (void)order, (void)v;
    return error((Instance *)comp, "fmi2SetRealInputDerivatives: inputs are held constant");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)vr, (void)n, (void)order, (void)v;
    return error((Instance *)comp, "fmi2GetRealOutputDerivatives: not provided");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real step, fmi2Boolean noSetPrior) {
    Instance *c = (Instance *)comp;
    (void)noSetPrior;
    if (!c) return fmi2Error;
    if (c->d.mode != ST_STEP) return error(c, "fmi2DoStep: not initialised");
    double h = c->d.r[H], ratio = step / h, nsub = nearbyint(ratio), index = t / h, j0 = nearbyint(index);
    if (!(step > 0.0) || nsub < 1.0 || fabs(ratio - nsub) > STEP_RTOL * fmax(1.0, ratio))
        return error(c, "fmi2DoStep: communication step %.17g s is not a whole number of h = %.17g s", step, h);
    if (fabs(index - j0) > STEP_RTOL * fmax(1.0, index) || (long)j0 != c->d.j)
        return error(c, "fmi2DoStep: communication point %.17g s is not the FMU's time %.17g s", t, c->d.j * h);
    for (long i = 0; i < (long)nsub; i++) rk4(c->d.r, c->d.s, h);
    c->d.j += (long)nsub;
    for (int i = 0; i < N_STATE; i++)
        if (!isfinite(c->d.s[i])) {
            c->d.mode = ST_ERROR;
            return error(c, "fmi2DoStep: the state became non-finite at t = %.17g s", c->d.j * h);
        }
    outputs(&c->d);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) { return error((Instance *)comp, "fmi2CancelStep: nothing to cancel"); }

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *v) {
    (void)comp, (void)s, (void)v;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *v) {
    Instance *c = (Instance *)comp;
    if (c && s == fmi2LastSuccessfulTime && v) {
        *v = c->d.j * c->d.r[H];
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *v) {
    (void)comp, (void)s, (void)v;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)comp, (void)s, (void)v;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *v) {
    (void)comp, (void)s, (void)v;
    return fmi2Discard;
}
