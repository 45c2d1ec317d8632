/* Online Riemann-Liouville integral, product-integration trapezoid (see rl_integral.h).
 *
 * The tables are a literal transcription of fomuav_link/fractional (kernels.py:
 * trapezoid_weights, phi_start, phi_end; soe.py: build_soe steps (1)-(27)), same operations in
 * the same order. The steps themselves (memory.py: FullHistory, SOEHistory; operators.py:
 * RLIntegral) are NOT transcribed: they call the shared kernel fomuav_frac.c (fk_rl_step,
 * fk_full_lagged), the very file the Python operators run through ctypes.
 *
 *   I(t_{n+1}) = (Wa[0]*a_n + Wb[0]*b_n) + lagged,   Wa[m] = h**b A_m, Wb[m] = h**b B_m
 *
 *   full:  lagged = sum_{j<n} (a_j Wa[n-j] + b_j Wb[n-j])  (numpy's pairwise summation order)
 *   soe:   lagged = S, one sequential sum of the near terms (Wa[p+1] bufa[p] + Wb[p+1] bufb[p]),
 *          p = 0 .. n_near-2, then of the modes H[l], l = 0 .. L-1; then commit:
 *          H[l] = E_l H[l] + (Fa_l oa + Fb_l ob) with (oa, ob) the record leaving the near field,
 *          shift the near buffer, bufa[0] = a_n, bufb[0] = b_n.
 *   order 1: I = I + ((0.5*h)*a + (0.5*h)*b) whatever the memory.
 *
 * Bit-identical to Python (no known difference): every pow, exp, expm1, log, sin, sqrt
 * below is libm's, and the Python side calls the same libm for each of them (Python's
 * math module; Gamma through ctypes to this tgamma, fomuav_link/fractional/_libm.py,
 * because CPython's math.gamma is its own code), never numpy's SIMD versions. The series
 * coefficients (k+1)/(k+2)! are one correctly rounded division of two exact doubles
 * ((k+2)! <= 21! is exact in binary64), as Python's int/int division. tgamma and pow
 * only ever get run-time arguments here, so the compiler cannot fold them (gcc folds
 * constant calls with MPFR, which may round differently from libm).
 */
#include <math.h>
#include <stdlib.h>

#include "rl_integral.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* the constants of the Python numerics, generated from them (fomuav_frac_constants.h) */
#define N_NEAR FK_N_NEAR
#define SERIES_FROM FK_SERIES_FROM
#define SERIES_TERMS FK_SERIES_TERMS
#define PHI_TERMS FK_PHI_TERMS
#define PHI_SERIES_BELOW FK_PHI_SERIES_BELOW
#define SOE_SPARE FK_SOE_SPARE

static const char *grow(const fmi2CallbackFunctions *cb, double **p, long *cap, long need, long width) {
    if (need <= *cap) return 0;
    long c = *cap ? *cap : 256;
    while (c < need) c *= 2;
    double *d = (double *)fomuav_alloc(cb, (size_t)c * (size_t)width * sizeof(double));
    if (!d) return "out of memory (history)";
    if (*p) {
        memcpy(d, *p, (size_t)(*cap) * (size_t)width * sizeof(double));
        fomuav_free(cb, *p);
    }
    *p = d;
    *cap = c;
    return 0;
}

static double *alloc_doubles(const fmi2CallbackFunctions *cb, long n) {
    return (double *)fomuav_alloc(cb, (size_t)(n > 0 ? n : 1) * sizeof(double));
}

/* ------------------------------------------------------------------ kernels.py */

static void binomials(double c, double out[SERIES_TERMS + 1]) {
    out[0] = 1.0;
    for (int k = 1; k <= SERIES_TERMS; k++) out[k] = out[k - 1] * (c - (double)k + 1.0) / (double)k;
}

/* (A_m, B_m) for m in [m0, m1), times scale = h**b (operators.make_rl_history) */
static void trapezoid_weights(double b, long m0, long m1, double scale, double *wa, double *wb) {
    double g2 = tgamma(b + 2.0);
    double cb[SERIES_TERMS + 1], cb1[SERIES_TERMS + 1];
    binomials(b, cb);
    binomials(b + 1.0, cb1);
    for (long i = m0; i < m1; i++) {
        double m = (double)i, A, B;
        if (m < SERIES_FROM) {
            A = (pow(m, b + 1.0) - (m - b) * pow(m + 1.0, b)) / g2;
            B = (pow(m + 1.0, b + 1.0) - pow(m, b) * (m + b + 1.0)) / g2;
        } else {
            double x = 1.0 / m, sa = 0.0, sb = 0.0;
            for (int k = SERIES_TERMS; k > 1; k--) {
                sa = (sa + (b * cb[k - 1] - cb[k])) * x;
                sb = (sb + cb1[k]) * x;
            }
            sa = sa * x;
            sb = sb * x;
            double s = pow(m, b + 1.0) / g2;
            A = s * sa;
            B = s * sb;
        }
        wa[i - m0] = scale * A;
        wb[i - m0] = scale * B;
    }
}

static double factorial(int n) {
    double f = 1.0;
    for (int k = 2; k <= n; k++) f *= (double)k;
    return f;
}

static double phi_series(double z, int end_value) {
    double coef[PHI_TERMS];
    for (int k = 0; k < PHI_TERMS; k++) coef[k] = (end_value ? 1.0 : (double)(k + 1)) / factorial(k + 2);
    double s = coef[PHI_TERMS - 1];
    for (int k = PHI_TERMS - 2; k >= 0; k--) s = s * (-z) + coef[k];
    return s;
}

/* int_0^1 exp(-z r) r dr */
static double phi_start(double z) {
    if (z < PHI_SERIES_BELOW) return phi_series(z, 0);
    return (-expm1(-z) - z * exp(-z)) / (z * z);
}

/* int_0^1 exp(-z r) (1 - r) dr */
static double phi_end(double z) {
    if (z < PHI_SERIES_BELOW) return phi_series(z, 1);
    return (z + expm1(-z)) / (z * z);
}

/* ------------------------------------------------------------------ soe.py build_soe */

/* Fills rates/weights (allocated here, size *L). Returns 0 or a message. */
static const char *build_soe(const fmi2CallbackFunctions *cb, double beta, double dt, double horizon, double tol,
                             int n_near, double **rates_out, double **weights_out, int *L) {
    if (!(beta > 0.0 && beta < 1.0)) return "SOE: beta must lie in (0, 1)";
    if (!(tol > 0.0 && tol <= 1e-2)) return "SOE: soe_tol must lie in (0, 1e-2]";
    if (!(horizon > n_near * dt) || !isfinite(horizon)) return "SOE: soe_horizon must exceed 10 internal steps";
    double t_min = n_near * dt;                                   /* (1) */
    double c = sin(M_PI * beta) / M_PI;                           /* (2) */
    double eps = tol / 4.0;                                       /* (3) */
    double L0 = log(2.0 / eps);                                   /* (4) */
    double hx0 = M_PI * M_PI / L0;                                /* (5) */
    double delta = (1.0 - beta) * hx0 / (2.0 * M_PI);             /* (6) */
    double hx = 2.0 * M_PI * (M_PI / 2.0 - delta) / log(1.0 + 2.0 * pow(sin(delta), beta - 1.0) / eps); /* (7) */
    double Lh = log(2.0 * hx / (eps * tgamma(1.0 - beta)));       /* (8) */
    double sigma_hi = Lh + (1.0 - beta) * log(2.0 * Lh);          /* (9) */
    double x_hi = log(sigma_hi / t_min);                          /* (10) */
    double sigma_c = pow(24.0 * eps * tgamma(2.0 - beta), 1.0 / (5.0 - beta)); /* (11) */
    double x_c = log(sigma_c / horizon);                          /* (12) */
    long n = (long)floor((x_hi - x_c) / hx) + 1;                  /* (13) */
    if (n < 1 || n > 100000) return "SOE: table size out of range";
    double *rates = alloc_doubles(cb, n + 2), *weights = alloc_doubles(cb, n + 2);
    if (!rates || !weights) {
        fomuav_free(cb, rates);
        fomuav_free(cb, weights);
        return "out of memory (SOE table)";
    }
    for (long l = 0; l < n; l++) {
        double x = x_c + (double)l * hx;                          /* (14) */
        rates[l + 2] = exp(x);                                    /* (15) */
        weights[l + 2] = c * hx * exp((1.0 - beta) * x);          /* (16) */
    }
    double mu[4];
    for (int k = 0; k < 4; k++) mu[k] = 1.0 / expm1((1.0 - beta + (double)k) * hx); /* (17) */
    double D = mu[0] * mu[2] - mu[1] * mu[1];                     /* (18) */
    double p = (mu[1] * mu[2] - mu[0] * mu[3]) / D;               /* (19) */
    double q = (mu[1] * mu[3] - mu[2] * mu[2]) / D;               /* (20) */
    double r_big = (-p + sqrt(p * p - 4.0 * q)) / 2.0;            /* (21) */
    double r_sml = q / r_big;                                     /* (22) */
    double v_big = (mu[1] - r_sml * mu[0]) / (r_big - r_sml);     /* (23) */
    double v_sml = mu[0] - v_big;                                 /* (24) */
    double S_c = exp(x_c);                                        /* (25) */
    double A = c * hx * exp((1.0 - beta) * x_c);
    rates[0] = S_c * r_sml;                                       /* (26), (27) */
    rates[1] = S_c * r_big;
    weights[0] = A * v_sml;
    weights[1] = A * v_big;
    *rates_out = rates;
    *weights_out = weights;
    *L = (int)(n + 2);
    return 0;
}

/* ------------------------------------------------------------------ operators.py RLIntegral */

const char *rl_init(RLIntegral *rl, const fmi2CallbackFunctions *cb, double beta, double h, int soe, double tol,
                    double horizon) {
    memset(rl, 0, sizeof *rl);
    if (!(beta > 0.0 && beta <= 1.0)) return "order must lie in (0, 1]";
    if (!(h > 0.0) || !isfinite(h)) return "step h must be a finite number > 0";
    rl->beta = beta;
    rl->h = h;
    rl->soe = soe;
    rl->tol = tol;
    rl->horizon = horizon;
    if (beta == 1.0) return 0; /* plain trapezoid running sum */
    double scale = pow(h, beta);
    if (!soe) {
        rl->wcap = 0;
        return 0; /* weights are computed as the history grows */
    }
    const char *err = build_soe(cb, beta, h, horizon, tol, N_NEAR, &rl->rates, &rl->weights, &rl->L);
    if (err) return err;
    int L = rl->L;
    const long M = N_NEAR - 1, R = M > SOE_SPARE ? M : SOE_SPARE;
    rl->n_near = N_NEAR;
    rl->na = alloc_doubles(cb, N_NEAR);
    rl->nb = alloc_doubles(cb, N_NEAR);
    rl->decay = alloc_doubles(cb, L);
    rl->F = alloc_doubles(cb, 2L * L);
    rl->modes = alloc_doubles(cb, 3L * L);
    rl->wnear = alloc_doubles(cb, 2 * M);
    rl->hist = alloc_doubles(cb, 6 * (R + (M > 1 ? M : 1)));
    if (!rl->na || !rl->nb || !rl->decay || !rl->F || !rl->modes || !rl->wnear || !rl->hist) {
        rl_free(rl, cb);
        return "out of memory (SOE state)";
    }
    trapezoid_weights(beta, 0, N_NEAR, scale, rl->na, rl->nb);
    for (long p = 0; p < M; p++) {
        rl->wnear[2 * p] = rl->na[p + 1];
        rl->wnear[2 * p + 1] = rl->nb[p + 1];
    }
    for (int l = 0; l < L; l++) {
        double z = rl->rates[l] * h;
        double damp = exp(-z * (double)N_NEAR);
        double wd = rl->weights[l] * h;
        rl->decay[l] = exp(-z);
        rl->F[l] = (wd * phi_start(z)) * damp;
        rl->F[L + l] = (wd * phi_end(z)) * damp;
    }
    memset(rl->modes, 0, sizeof(double) * 3 * (size_t)L);
    memset(rl->hist, 0, sizeof(double) * 6 * (size_t)(R + (M > 1 ? M : 1)));
    rl->st[0] = R;
    rl->st[1] = 0;
    FkSoe k = {M, 2, 3, L, R, rl->hist, rl->modes, rl->wnear, rl->F, rl->decay, rl->st};
    rl->k = k;
    return 0;
}

void rl_free(RLIntegral *rl, const fmi2CallbackFunctions *cb) {
    double **arrays[] = {&rl->hist, &rl->wa, &rl->wb, &rl->rates, &rl->weights, &rl->F,
                         &rl->wnear, &rl->decay, &rl->modes, &rl->na, &rl->nb};
    for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; i++) {
        fomuav_free(cb, *arrays[i]);
        *arrays[i] = 0;
    }
}

static const char *full_weights(RLIntegral *rl, const fmi2CallbackFunctions *cb, long upto) {
    if (upto < rl->wn) return 0;
    long cap = rl->wcap, cap2 = rl->wcap;
    const char *err = grow(cb, &rl->wa, &cap, upto + 1, 1);
    if (!err) err = grow(cb, &rl->wb, &cap2, upto + 1, 1);
    if (err) return err;
    rl->wcap = cap;
    trapezoid_weights(rl->beta, rl->wn, upto + 1, pow(rl->h, rl->beta), rl->wa + rl->wn, rl->wb + rl->wn);
    rl->wn = upto + 1;
    return 0;
}

static const char *step_full(RLIntegral *rl, const fmi2CallbackFunctions *cb, const double a[3], const double b[3],
                             double out[3]) {
    long n = rl->n;
    const char *err = grow(cb, &rl->hist, &rl->cap, n + 1, 6);
    if (!err) err = full_weights(rl, cb, n);
    if (err) return err;
    double *terms = alloc_doubles(cb, n);
    if (!terms) return "out of memory (full memory sum)";
    double lagged[3]; /* record j, channel c, sample p at hist[6 j + 3 c + p] */
    fk_full_lagged(2, 3, n, rl->hist, 3, 1, 6, rl->wa, rl->wb, terms, lagged);
    for (int c = 0; c < 3; c++) out[c] = (rl->wa[0] * a[c] + rl->wb[0] * b[c]) + lagged[c];
    fomuav_free(cb, terms);
    double *e = rl->hist + 6 * n;
    for (int c = 0; c < 3; c++) {
        e[c] = a[c];
        e[3 + c] = b[c];
    }
    return 0;
}

const char *rl_step(RLIntegral *rl, const fmi2CallbackFunctions *cb, const double gs[3], const double ge[3],
                    double out[3]) {
    if (rl->beta == 1.0) {
        double half = 0.5 * rl->h;
        for (int c = 0; c < 3; c++) {
            rl->sum[c] = rl->sum[c] + (half * gs[c] + half * ge[c]);
            out[c] = rl->sum[c];
        }
    } else if (rl->soe) {
        rl->k.state = rl->st; /* the struct may have been moved (a copied instance) */
        if (fk_rl_step(&rl->k, rl->na[0], rl->nb[0], gs, ge, out)) { /* not finite: commit anyway */
            double *slot = fk_soe_slot(&rl->k);
            memcpy(slot, gs, 3 * sizeof(double));
            memcpy(slot + 3, ge, 3 * sizeof(double));
            fk_soe_commit(&rl->k);
        }
    } else {
        const char *err = step_full(rl, cb, gs, ge, out);
        if (err) return err;
    }
    rl->n += 1;
    return 0;
}

void rl_write(const RLIntegral *rl, Writer *w) {
    w_long(w, rl->n);
    w_doubles(w, rl->sum, 3);
    if (rl->beta == 1.0) return;
    if (rl->soe) { /* the near window, lag 1 first, then the modes */
        w_doubles(w, rl->hist + 6 * rl->st[0], (size_t)(6 * (rl->n_near - 1)));
        w_doubles(w, rl->modes, (size_t)(3 * rl->L));
    } else {
        w_doubles(w, rl->hist, (size_t)(6 * rl->n));
    }
}

const char *rl_read(RLIntegral *rl, const fmi2CallbackFunctions *cb, Reader *r) {
    long n = r_long(r);
    r_doubles(r, rl->sum, 3);
    if (r->failed || n < 0) return "state truncated (integral)";
    if (rl->beta != 1.0) {
        if (rl->soe) {
            rl->st[0] = rl->k.R;
            rl->st[1] = n;
            r_doubles(r, rl->hist + 6 * rl->st[0], (size_t)(6 * (rl->n_near - 1)));
            r_doubles(r, rl->modes, (size_t)(3 * rl->L));
        } else {
            const char *err = grow(cb, &rl->hist, &rl->cap, n, 6);
            if (!err && n > 0) err = full_weights(rl, cb, n - 1);
            if (err) return err;
            r_doubles(r, rl->hist, (size_t)(6 * n));
        }
        if (r->failed) return "state truncated (history)";
    }
    rl->n = n;
    return 0;
}
