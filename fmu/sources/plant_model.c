/* The plant of SPEC section 2, one vehicle, as an FMU: variables, checks, substeps.
 *
 * The physics (signals, payload, actuator, acceleration) is the shared kernel's
 * (fomuav_link/fractional/csrc/fomuav_frac.c: fk_acceleration, the file the Python plant runs
 * through ctypes), fed from the FMU variables; the formulas, in the Python plant's order
 * (compiled with -ffp-contract=off: no fused multiply-add):
 *
 *   signal (signals.py)   acc = 0.0; for each term in order: acc = acc + amp * fn(omega * t + phase)
 *   payload (payload.py)  p = 0; for each breakpoint b: end = t_b + ramp_b;
 *                         if t >= end: p = mass_b
 *                         else if ramp_b > 0 and t >= t_b: p = p + (mass_b - p) * ((t - t_b) / ramp_b)
 *                         m(t) = m_u + p
 *   actuator (actuator.py) raw = eff * u_c + f(t); u = min(max(raw, lower), upper);
 *                         saturated = raw < lower || raw > upper
 *   plant (plant.py)      per substep j (t_j = j * h, a product):
 *                         acc(t) = (u(t) + d(t)) / m(t); acc_z = acc_z - g
 *                         v_{j+1} = v0 + Iv.step(acc(t_j), acc(t_{j+1}))
 *                         x_{j+1} = x0 + Ix.step(v_j, v_{j+1})
 *   outputs               x, v, m(t_end), u(t_end), saturated(t_end); at t = 0 u = 0, saturated = 0.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "plant_model.h"

#if MAX_TERMS > FK_MAX_TERMS || MAX_PAYLOAD > FK_MAX_PAYLOAD
#error "the FMU's signal terms or payload breakpoints exceed the kernel's vehicle record (fomuav_frac.h)"
#endif

#define PAYLOAD_STRIDE 3 /* payload_t_i, payload_mass_i, payload_ramp_i */
#define TERM_STRIDE 3    /* <sig>_<axis>_i_amp, _omega, _phase */

static const double REAL_START[N_REAL] = REAL_STARTS;
static const int INTEGER_START[N_INTEGER] = INTEGER_STARTS;
static const int BOOLEAN_START[N_BOOLEAN] = BOOLEAN_STARTS;

static const int AMP0[2][3] = {{VR_BIAS_X_1_AMP, VR_BIAS_Y_1_AMP, VR_BIAS_Z_1_AMP},
                               {VR_DIST_X_1_AMP, VR_DIST_Y_1_AMP, VR_DIST_Z_1_AMP}};
static const int COS0[2][3] = {{VR_BIAS_X_1_COS, VR_BIAS_Y_1_COS, VR_BIAS_Z_1_COS},
                               {VR_DIST_X_1_COS, VR_DIST_Y_1_COS, VR_DIST_Z_1_COS}};
static const int NTERMS[2][3] = {{VR_N_BIAS_X, VR_N_BIAS_Y, VR_N_BIAS_Z}, {VR_N_DIST_X, VR_N_DIST_Y, VR_N_DIST_Z}};
static const char *SIG_NAME[2] = {"bias", "dist"};
static const char AXIS[3] = {'x', 'y', 'z'};

void plant_defaults(Plant *p) {
    memset(p, 0, sizeof *p);
    memcpy(p->r, REAL_START, sizeof REAL_START);
    for (int k = 0; k < N_INTEGER; k++) p->i[k] = INTEGER_START[k];
    for (int k = 0; k < N_BOOLEAN; k++) p->b[k] = BOOLEAN_START[k];
#ifdef FOMUAV_FIXED_ALPHA
    p->r[VR_ALPHA] = FOMUAV_FIXED_ALPHA;
#endif
}

double plant_alpha(const Plant *p) {
#ifdef FOMUAV_FIXED_ALPHA
    (void)p;
    return FOMUAV_FIXED_ALPHA;
#else
    return p->r[VR_ALPHA];
#endif
}

/* The vehicle record of the shared kernel (fomuav_frac.h) from the variables */
static void vehicle_of(const Plant *p, FkVehicle *v) {
    static const int EFF[3] = {VR_EFFECTIVENESS_X, VR_EFFECTIVENESS_Y, VR_EFFECTIVENESS_Z};
    static const int LO[3] = {VR_SAT_LOWER_X, VR_SAT_LOWER_Y, VR_SAT_LOWER_Z};
    static const int HI[3] = {VR_SAT_UPPER_X, VR_SAT_UPPER_Y, VR_SAT_UPPER_Z};
    memset(v, 0, sizeof *v);
    for (int a = 0; a < 3; a++) {
        v->eff[a] = p->r[EFF[a]];
        v->lower[a] = p->r[LO[a]];
        v->upper[a] = p->r[HI[a]];
    }
    v->m_u = p->r[VR_M_U];
    for (int sig = 0; sig < 2; sig++)
        for (int a = 0; a < 3; a++) {
            int n = p->i[NTERMS[sig][a]];
            v->n_terms[sig][a] = n;
            for (int k = 0; k < n; k++) {
                const double *term = p->r + AMP0[sig][a] + TERM_STRIDE * k;
                v->amp[sig][a][k] = term[0];
                v->omega[sig][a][k] = term[1];
                v->phase[sig][a][k] = term[2];
                v->is_cos[sig][a][k] = p->b[COS0[sig][a] + k] ? 1 : 0;
            }
        }
    v->n_payload = p->i[VR_N_PAYLOAD];
    for (int k = 0; k < p->i[VR_N_PAYLOAD]; k++) {
        const double *bp = p->r + VR_PAYLOAD_T_1 + PAYLOAD_STRIDE * k;
        v->pay_t[k] = bp[0];
        v->pay_mass[k] = bp[1];
        v->pay_ramp[k] = bp[2];
    }
}

static void acceleration(const Plant *p, const FkVehicle *veh, double t, double acc[3], double u[3], int sat[3],
                         double *m) {
    static const int IN[3] = {VR_U_C_X, VR_U_C_Y, VR_U_C_Z};
    const double uc[3] = {p->r[IN[0]], p->r[IN[1]], p->r[IN[2]]};
    int64_t s64[3];
    fk_acceleration(veh, p->r[VR_G], uc, t, acc, u, s64, m);
    for (int a = 0; a < 3; a++) sat[a] = (int)s64[a];
}

static void set_outputs(Plant *p, double m, const double u[3], const int sat[3]) {
    static const int X[3] = {VR_X, VR_Y, VR_Z}, V[3] = {VR_VX, VR_VY, VR_VZ};
    static const int U[3] = {VR_U_X, VR_U_Y, VR_U_Z};
    static const int S[3] = {VR_SATURATED_X, VR_SATURATED_Y, VR_SATURATED_Z};
    for (int a = 0; a < 3; a++) {
        p->r[X[a]] = p->x[a];
        p->r[V[a]] = p->v[a];
        p->r[U[a]] = u[a];
        p->b[S[a]] = sat[a] ? fmi2True : fmi2False;
    }
    p->r[VR_M_TRUE] = m;
}

static int fail(char *msg, size_t len, const char *fmt, const char *name, double value) {
    snprintf(msg, len, fmt, name, value);
    return 1;
}

static int check_parameters(const Plant *p, char *msg, size_t len) {
    double alpha = plant_alpha(p);
    if (!(alpha > 0.0 && alpha <= 1.0)) return fail(msg, len, "parameter %s must lie in (0, 1], got %g", "alpha", alpha);
    if (!(p->r[VR_G] > 0.0)) return fail(msg, len, "parameter %s must be > 0, got %g", "g", p->r[VR_G]);
    if (!(p->r[VR_M_U] > 0.0)) return fail(msg, len, "parameter %s must be > 0 kg, got %g", "m_u", p->r[VR_M_U]);
    if (!(p->r[VR_H] > 0.0) || !isfinite(p->r[VR_H]))
        return fail(msg, len, "parameter %s must be a finite step > 0 s, got %g", "h", p->r[VR_H]);
    int np = p->i[VR_N_PAYLOAD];
    if (np < 1 || np > MAX_PAYLOAD)
        return fail(msg, len, "parameter %s must lie in [1, " "8" "], got %g", "n_payload", (double)np);
    double last = -INFINITY;
    for (int k = 0; k < np; k++) {
        const double *bp = p->r + VR_PAYLOAD_T_1 + PAYLOAD_STRIDE * k;
        char name[40];
        snprintf(name, sizeof name, "payload_t_%d", k + 1);
        if (!(bp[0] >= last)) return fail(msg, len, "parameter %s must be >= the previous t + ramp, got %g", name, bp[0]);
        snprintf(name, sizeof name, "payload_mass_%d", k + 1);
        if (!(bp[1] >= 0.0)) return fail(msg, len, "parameter %s must be >= 0 kg, got %g", name, bp[1]);
        snprintf(name, sizeof name, "payload_ramp_%d", k + 1);
        if (!(bp[2] >= 0.0)) return fail(msg, len, "parameter %s must be >= 0 s, got %g", name, bp[2]);
        last = bp[0] + bp[2];
    }
    for (int s = 0; s < 2; s++)
        for (int a = 0; a < 3; a++) {
            int n = p->i[NTERMS[s][a]];
            if (n < 0 || n > MAX_TERMS) {
                char name[16];
                snprintf(name, sizeof name, "n_%s_%c", SIG_NAME[s], AXIS[a]);
                return fail(msg, len, "parameter %s must lie in [0, 4], got %g", name, (double)n);
            }
        }
    static const int EFF[3] = {VR_EFFECTIVENESS_X, VR_EFFECTIVENESS_Y, VR_EFFECTIVENESS_Z};
    static const int LO[3] = {VR_SAT_LOWER_X, VR_SAT_LOWER_Y, VR_SAT_LOWER_Z};
    static const int HI[3] = {VR_SAT_UPPER_X, VR_SAT_UPPER_Y, VR_SAT_UPPER_Z};
    for (int a = 0; a < 3; a++) {
        char name[24];
        snprintf(name, sizeof name, "effectiveness_%c", AXIS[a]);
        double e = p->r[EFF[a]];
        if (!(e > 0.0 && e <= 1.0)) return fail(msg, len, "parameter %s must lie in (0, 1], got %g", name, e);
        snprintf(name, sizeof name, "sat_lower_%c", AXIS[a]);
        if (!(p->r[LO[a]] < p->r[HI[a]]))
            return fail(msg, len, "parameter %s must be < the upper bound, got %g", name, p->r[LO[a]]);
    }
    for (int k = 0; k < N_REAL; k++)
        if (!isfinite(p->r[k])) return fail(msg, len, "%s: value reference %g is not finite", "real variable", (double)k);
    if (p->b[VR_MEMORY_SOE] && !(p->r[VR_SOE_TOL] > 0.0 && p->r[VR_SOE_TOL] <= 1e-2))
        return fail(msg, len, "parameter %s must lie in (0, 1e-2], got %g", "soe_tol", p->r[VR_SOE_TOL]);
    if (!(p->r[VR_SOE_HORIZON] >= 0.0))
        return fail(msg, len, "parameter %s must be >= 0 s, got %g", "soe_horizon", p->r[VR_SOE_HORIZON]);
    return 0;
}

static int init_integrals(Plant *p, const fmi2CallbackFunctions *cb, char *msg, size_t len) {
    double horizon = p->r[VR_SOE_HORIZON];
    const char *err = rl_init(&p->iv, cb, plant_alpha(p), p->r[VR_H], p->b[VR_MEMORY_SOE], p->r[VR_SOE_TOL], horizon);
    if (!err) err = rl_init(&p->ix, cb, plant_alpha(p), p->r[VR_H], p->b[VR_MEMORY_SOE], p->r[VR_SOE_TOL], horizon);
    if (err) {
        snprintf(msg, len, "fractional integral: %s (alpha=%g, h=%g, soe_tol=%g, soe_horizon=%g)", err, plant_alpha(p),
                 p->r[VR_H], p->r[VR_SOE_TOL], horizon);
        rl_free(&p->iv, cb);
        rl_free(&p->ix, cb);
        return 1;
    }
    p->started = 1;
    return 0;
}

int plant_start(Plant *p, const fmi2CallbackFunctions *cb, double stop_time, char *msg, size_t len) {
    plant_free(p, cb);
    if (check_parameters(p, msg, len)) return 1;
    if (p->r[VR_SOE_HORIZON] == 0.0) p->r[VR_SOE_HORIZON] = stop_time > 0.0 ? stop_time : 3600.0;
    if (init_integrals(p, cb, msg, len)) return 1;
    static const int X0[3] = {VR_X0_X, VR_X0_Y, VR_X0_Z}, V0[3] = {VR_V0_X, VR_V0_Y, VR_V0_Z};
    for (int a = 0; a < 3; a++) {
        p->x[a] = p->r[X0[a]];
        p->v[a] = p->r[V0[a]];
    }
    p->j = 0;
    double u[3] = {0.0, 0.0, 0.0};
    int sat[3] = {0, 0, 0};
    FkVehicle veh;
    vehicle_of(p, &veh);
    set_outputs(p, fk_total_mass(&veh, 0.0), u, sat);
    return 0;
}

int plant_advance(Plant *p, const fmi2CallbackFunctions *cb, long nsub, char *msg, size_t len) {
    static const int X0[3] = {VR_X0_X, VR_X0_Y, VR_X0_Z}, V0[3] = {VR_V0_X, VR_V0_Y, VR_V0_Z};
    double h = p->r[VR_H];
    double acc0[3], acc1[3], u[3], m;
    int sat[3];
    double x[3], v[3], vn[3], ix[3], iv[3];
    FkVehicle veh;
    vehicle_of(p, &veh);
    memcpy(x, p->x, sizeof x);
    memcpy(v, p->v, sizeof v);
    long j = p->j;
    acceleration(p, &veh, (double)j * h, acc0, u, sat, &m);
    for (long s = 0; s < nsub; s++, j++) {
        acceleration(p, &veh, (double)(j + 1) * h, acc1, u, sat, &m);
        const char *err = rl_step(&p->iv, cb, acc0, acc1, iv);
        if (!err) {
            for (int a = 0; a < 3; a++) vn[a] = p->r[V0[a]] + iv[a];
            err = rl_step(&p->ix, cb, v, vn, ix);
        }
        if (err) {
            snprintf(msg, len, "step %ld: %s", j, err);
            return 1;
        }
        for (int a = 0; a < 3; a++) {
            x[a] = p->r[X0[a]] + ix[a];
            v[a] = vn[a];
        }
        memcpy(acc0, acc1, sizeof acc0);
    }
    for (int a = 0; a < 3; a++)
        if (!isfinite(x[a]) || !isfinite(v[a])) {
            snprintf(msg, len, "state not finite at internal step %ld (x = %g %g %g, v = %g %g %g)", j, x[0], x[1], x[2],
                     v[0], v[1], v[2]);
            return 1;
        }
    memcpy(p->x, x, sizeof x);
    memcpy(p->v, v, sizeof v);
    p->j = j;
    set_outputs(p, m, u, sat);
    return 0;
}

void plant_free(Plant *p, const fmi2CallbackFunctions *cb) {
    if (p->started) {
        rl_free(&p->iv, cb);
        rl_free(&p->ix, cb);
    }
    p->started = 0;
}

void plant_write(const Plant *p, Writer *w) {
    w_doubles(w, p->r, N_REAL);
    w_bytes(w, p->i, sizeof p->i);
    w_bytes(w, p->b, sizeof p->b);
    w_long(w, p->started);
    w_long(w, p->j);
    w_doubles(w, p->x, 3);
    w_doubles(w, p->v, 3);
    if (p->started) {
        rl_write(&p->iv, w);
        rl_write(&p->ix, w);
    }
}

int plant_read(Plant *p, const fmi2CallbackFunctions *cb, Reader *r, char *msg, size_t len) {
    plant_free(p, cb);
    r_doubles(r, p->r, N_REAL);
    r_bytes(r, p->i, sizeof p->i);
    r_bytes(r, p->b, sizeof p->b);
    long started = r_long(r);
    p->j = r_long(r);
    r_doubles(r, p->x, 3);
    r_doubles(r, p->v, 3);
    if (r->failed) {
        snprintf(msg, len, "FMU state truncated (%zu bytes)", r->size);
        return 1;
    }
    if (!started) return 0;
    if (init_integrals(p, cb, msg, len)) return 1;
    const char *err = rl_read(&p->iv, cb, r);
    if (!err) err = rl_read(&p->ix, cb, r);
    if (err) {
        snprintf(msg, len, "FMU state: %s", err);
        plant_free(p, cb);
        return 1;
    }
    return 0;
}
