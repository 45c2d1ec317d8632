/* The fractional memory kernel of fomuav-link: ONE C implementation of the history sums that
 * fomuav_link/fractional/memory.py (SOEHistory, FullHistory) defines, for P samples x C
 * channels, used by the Python operators through ctypes (fomuav_link/fractional/_ckernel.py)
 * and compiled into the plant FMU (fmu/sources/rl_integral.c) from this very file.
 *
 * Layouts are those of the numpy reference, so either implementation continues the other's
 * state bit for bit:
 *   SOE  buf (R + max(M, 1), C, P), the near window buf[pos .. pos + M) in lag order (lag 1
 *        first), M = n_near - 1; a new record goes to buf[pos - 1], then pos moves down; when
 *        pos == 0 the window is copied back to buf[R .. R + M) (values unchanged).
 *        H (L, P) the exponential modes; W (M, C) the near weights of lags 1 .. M;
 *        F (C, L) the mode entry coefficients; E (L,) exp(-z_l).
 *   full rec(c, p, j) = rec[c * sc + p * sp + j * sj], j = 0 .. n-1 chronological, C = 1 or 2;
 *        W0[m], W1[m] the weights of lag m of channels 0 and 1.
 *
 * Arithmetic (compile with -ffp-contract=off: no fused multiply-add), per sample p:
 *   near term  T_m = ((W[m,0] r_0) + W[m,1] r_1) + ...         (C = 1: W[m,0] r_0)
 *   SOE sum    S = T_0; S = S + T_1; ... S = S + T_{M-1}; S = S + H_0; ... S = S + H_{L-1}
 *              (one sequential sum; S = 0 when M + L == 0)
 *   absorb     X = ((F[0,l] o_0) + F[1,l] o_1) + ...;  H_l = E_l H_l + X
 *              (o = the record leaving the near field, lag M)
 *   full sum   t_j = (r_0j W0[n-j]) + r_1j W1[n-j]   (C = 1: r_0j W0[n-j]); S = numpy's pairwise sum of t
 */
#ifndef FOMUAV_FRAC_H
#define FOMUAV_FRAC_H

#include <stdint.h>

#include "fomuav_frac_constants.h"

typedef struct {
    int64_t M, C, P, L, R; /* near lags, channels, samples, modes, free slots below the window */
    double *buf;           /* (R + max(M, 1), C, P) */
    double *H;             /* (L, P) */
    const double *W;       /* (M, C) */
    const double *F;       /* (C, L) */
    const double *E;       /* (L,) */
    int64_t *state;        /* [pos, n]: window start, committed records */
} FkSoe;

/* The version of this interface (the Python loader checks it). */
int64_t fk_version(void);
/* sizeof(FkVehicle) (the Python loader checks its mirror of the struct). */
int64_t fk_sizeof_vehicle(void);

/* S over the near window and the modes, samples [0, P1) (P1 <= P), into out (P1,). */
void fk_soe_lagged(const FkSoe *h, int64_t P1, double *out);
/* Where the next record goes: a (C, P) slot (moves the window up first when needed). */
double *fk_soe_slot(FkSoe *h);
/* Commit the record written into fk_soe_slot(): the record at lag M enters the modes. */
void fk_soe_commit(FkSoe *h);

/* RLIntegral.step on an SOE history with C = 2: out = (w0a a + w0b b) + S; returns 1 (and
 * commits nothing) if out is not finite, else records (a, b), commits and returns 0. */
int fk_rl_step(FkSoe *h, double w0a, double w0b, const double *a, const double *b, double *out);
/* CaputoDerivative.push on an SOE history with C = 1: d = y - last; out = w0 d + S; returns 1
 * (nothing committed, last unchanged) if out is not finite, else records d, commits, last = y. */
int fk_l1_step(FkSoe *h, double w0, const double *y, double *last, double *out);
/* RLCascade.advance, S steps on an SOE history with C = 2, P = 2 P1, n_near > 1:
 * y_{j+1} = y0 + ((w0a f_i + w0b f_{i+1}) + S_y), record (f_i | y_j, f_{i+1} | y_{j+1});
 * at the last step z = z0 + ((w0a y_j + w0b y_{j+1}) + S_z). f (S + 1, P1); y (P1,) in/out;
 * scratch (P,). */
void fk_cascade_soe(FkSoe *h, int64_t S, double w0a, double w0b, const double *f, const double *y0,
                    const double *z0, double *y, double *z, double *scratch);

/* ------------------------------------------------------------------ the plant of SPEC section 2
 * One vehicle's parameters (fomuav_link/model: signals.py, payload.py, actuator.py, plant.py),
 * and its acceleration, in the order of operations of the Python plant:
 *   signal   acc = 0.0; for each term in order: acc = acc + amp * fn(omega * t + phase)
 *   payload  p = 0; for each breakpoint b: end = t_b + ramp_b;
 *            if t >= end: p = mass_b  else if ramp_b > 0 and t >= t_b: p = p + (mass_b - p) * ((t - t_b) / ramp_b)
 *            m(t) = m_u + p
 *   actuator raw = eff * u_c + f(t); u = min(max(raw, lower), upper); saturated = raw < lower || raw > upper
 *   plant    acc = (u + d(t)) / m(t); acc_z = acc_z - g
 */
/* FK_MAX_TERMS (terms per signal axis), FK_MAX_PAYLOAD (payload breakpoints): fomuav_frac_constants.h */

typedef struct {
    double eff[3], lower[3], upper[3], m_u;
    int64_t n_terms[2][3]; /* [0: bias f, 1: disturbance d][axis] */
    double amp[2][3][FK_MAX_TERMS], omega[2][3][FK_MAX_TERMS], phase[2][3][FK_MAX_TERMS];
    int64_t is_cos[2][3][FK_MAX_TERMS];
    int64_t n_payload;
    double pay_t[FK_MAX_PAYLOAD], pay_mass[FK_MAX_PAYLOAD], pay_ramp[FK_MAX_PAYLOAD];
} FkVehicle;

double fk_signal(const FkVehicle *v, int sig, int axis, double t);
double fk_total_mass(const FkVehicle *v, double t);
/* acc (3,) m/s^2 at time t for the held command uc (3,) N; also u (3,), sat (3,) and m. */
void fk_acceleration(const FkVehicle *v, double g, const double uc[3], double t, double acc[3], double u[3],
                     int64_t sat[3], double *m);
/* The plant's accelerations of n vehicles at t_j = (j0 + i) * h, i = 0 .. S: acc (S + 1, n, 3);
 * u_last (n, 3), sat_last (n, 3) and m_last (n,) at i = S. uc (n, 3). */
void fk_plant_acc(const FkVehicle *veh, int64_t n, double g, const double *uc, int64_t j0, int64_t S, double h,
                  double *acc, double *u_last, int64_t *sat_last, double *m_last);

/* numpy's pairwise summation of t[0 .. n) (umath loops: blocks of 128, 8 accumulators). */
double fk_pairwise_sum(const double *t, int64_t n);
/* The full-memory lagged sum of samples [0, P1), into out (P1,) (C = 1 or 2; 0 when n = 0);
 * scratch holds n doubles. */
void fk_full_lagged(int64_t C, int64_t P1, int64_t n, const double *rec, int64_t sc, int64_t sp, int64_t sj,
                    const double *W0, const double *W1, double *scratch, double *out);

/* ------------------------------------------------------------------ the containment law
 * AdaptiveSlidingMode.step of fomuav_link/control/law.py for n followers, in its order of
 * operations (surface.py, rbf.py, adaptation.py), one call a step. Per element (p over (n, 3)):
 *   ie   = (s_w0a last + s_w0b e) + S_surf                    (I^(1-a) e, the RL step)
 *   sig  = sign(e) pow(|e|, rho);  s = (ie + l1 e) + l2 sig;  s = ev + s if with_velocity
 *   sw   = sign(s) | clip(s / phi, -1, 1);  u = (-m) ((k1 s) + (k2 sw))
 *   NN   z = [e, ev] / span (6,); d2_c = pairwise_sum_j (z_j - c_cj)^2; phi_c = exp((-d2_c) inv_w2)
 *        nn_j = pairwise_sum_c (W_jc phi_c); u = u - nn; r_jc = nn_coef (s_j phi_c)
 *        W' = W0 + ((w_w0a r + w_w0b r) + S_w)
 *   u_z  = u_z + m g
 *   mass r = mass_coef s_z (0 where projected and pushing outward); m' = m0 + ((m_w0a r + m_w0b r)
 *        + S_m), clipped to [lower, upper] when projected
 * sign(0) = +0, sign(NaN) = NaN, clip keeps -0 and NaN (numpy's sign and clip); pow and exp are
 * the C library's (the numpy reference calls them through Python's math). Nothing is committed
 * unless every input and output is finite: fk_law_step then returns 1 and the caller takes the
 * numpy path for that step (which raises or goes on exactly as it always does). */
typedef struct {
    int64_t n, C;                     /* followers; RBF centres (0: no NN term) */
    int64_t with_velocity, boundary;  /* s leads with ev; switching: 0 sign, 1 boundary layer */
    int64_t adapt_mass, project;      /* mass law on; projection onto [lower, upper] */
    double l1, l2, rho, k1, k2, phi, g, span, inv_w2, nn_coef, mass_coef, lower, upper;
    FkSoe *surf;                      /* I^(1-a) of e, P = 3n */
    double s_w0a, s_w0b;
    const double *last_e;             /* (n, 3) the previous e */
    FkSoe *wts;                       /* I^a of the weight rates, P = 3 n C (NULL: no NN) */
    double w_w0a, w_w0b;
    const double *w0, *w;             /* (n, 3, C) y0 and the value W at t_k */
    const double *centres;            /* (C, 6) */
    FkSoe *mass;                      /* I^a of the mass rates, P = n (NULL: fixed mass) */
    double m_w0a, m_w0b;
    const double *m0, *m;             /* (n,) y0 and the value at t_k (the fixed mass without the law) */
    double *scratch;                  /* 6 + C doubles */
} FkLaw;

int64_t fk_sizeof_law(void);
/* Outputs: u, s, nn (n, 3); ie (n, 3); rate_w, w_next (n, 3, C); rate_m, m_next (n,). */
int fk_law_step(const FkLaw *L, const double *e, const double *ev, double *u, double *s, double *nn, double *ie,
                double *rate_w, double *w_next, double *rate_m, double *m_next);

#endif
