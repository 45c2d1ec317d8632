/* Online Riemann-Liouville integral I^beta of a 3-vector integrand, product-integration
 * trapezoid (the integrand is linear on each step), full or sum-of-exponentials memory.
 *
 * The C transcription of fomuav_link/fractional (RLIntegral, build_soe); the
 * formulas and their order of operations are in rl_integral.c.
 */
#ifndef FOMUAV_RL_INTEGRAL_H
#define FOMUAV_RL_INTEGRAL_H

#include "buffer.h"
#include "fomuav_frac.h"

typedef struct {
    /* configuration */
    double beta; /* order, 0 < beta <= 1 */
    double h;    /* step, s */
    int soe;     /* 1: sum-of-exponentials memory, 0: full memory */
    double tol, horizon;
    /* steps taken */
    long n;
    /* order 1: the running trapezoid sum */
    double sum[3];
    /* history of the integrand: (g_start, g_end) of each step, 6 doubles a step.
     * Full memory keeps every step; SOE keeps the last n_near steps (a ring). */
    long cap;
    double *hist;
    /* full memory: product-integration weights per lag m, cached */
    long wn, wcap;
    double *wa, *wb;
    /* SOE table and modes */
    int n_near;
    int L;
    double *rates, *weights; /* (L,) */
    double *na, *nb;         /* (n_near,) exact near-field weights */
    /* the SOE history in the layout of the shared kernel (fomuav_frac.h, FkSoe): near window in
     * hist (R + n_near - 1 records of (a0 a1 a2 b0 b1 b2)), modes (L, 3), near weights wnear
     * (n_near - 1, 2) of lags 1 .., entries F (2, L), decay (L,), st = [pos, n] */
    double *modes, *wnear, *F, *decay;
    int64_t st[2];
    FkSoe k;
} RLIntegral;

/* Returns 0 on success, or a static message naming what is wrong. */
const char *rl_init(RLIntegral *rl, const fmi2CallbackFunctions *cb, double beta, double h, int soe, double tol,
                    double horizon);
void rl_free(RLIntegral *rl, const fmi2CallbackFunctions *cb);
/* I^beta g at t_{n+1}, g linear on [t_n, t_{n+1}] from gs to ge. Returns 0, or a message. */
const char *rl_step(RLIntegral *rl, const fmi2CallbackFunctions *cb, const double gs[3], const double ge[3],
                    double out[3]);
void rl_write(const RLIntegral *rl, Writer *w);
/* Restores into an initialised rl (same configuration). Returns 0, or a message. */
const char *rl_read(RLIntegral *rl, const fmi2CallbackFunctions *cb, Reader *r);

#endif
