/* Online Riemann-Liouville integral, product-integration trapezoid (see rl_integral.h).
 *
 * PLACEHOLDER until fomuav_link/fractional/operators.py lands: full memory only.
 */
#include <math.h>
#include <stdlib.h>

#include "rl_integral.h"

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
    (void)cb;
    if (soe) return "soe memory not implemented yet";
    return 0;
}

void rl_free(RLIntegral *rl, const fmi2CallbackFunctions *cb) {
    double **arrays[] = {&rl->hist, &rl->wa, &rl->wb, &rl->rates, &rl->weights, &rl->ca,
                         &rl->cb, &rl->decay, &rl->modes, &rl->na, &rl->nb};
    for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; i++) {
        fomuav_free(cb, *arrays[i]);
        *arrays[i] = 0;
    }
}

static const char *full_weights(RLIntegral *rl, const fmi2CallbackFunctions *cb, long upto) {
    long cap = rl->wcap, cap2 = rl->wcap;
    const char *err = grow(cb, &rl->wa, &cap, upto + 1, 1);
    if (!err) err = grow(cb, &rl->wb, &cap2, upto + 1, 1);
    if (err) return err;
    rl->wcap = cap;
    double b = rl->beta;
    for (long m = rl->wn; m <= upto; m++) {
        double P = (pow((double)(m + 1), b) - pow((double)m, b)) / b;
        double Q = (pow((double)(m + 1), b + 1.0) - pow((double)m, b + 1.0)) / (b + 1.0);
        rl->wa[m] = Q - (double)m * P;
        rl->wb[m] = (double)(m + 1) * P - Q;
    }
    if (upto + 1 > rl->wn) rl->wn = upto + 1;
    return 0;
}

const char *rl_step(RLIntegral *rl, const fmi2CallbackFunctions *cb, const double gs[3], const double ge[3],
                    double out[3]) {
    long n = rl->n;
    const char *err = grow(cb, &rl->hist, &rl->cap, n + 1, 6);
    if (!err) err = full_weights(rl, cb, n);
    if (err) return err;
    double *e = rl->hist + 6 * n;
    for (int a = 0; a < 3; a++) {
        e[a] = gs[a];
        e[3 + a] = ge[a];
    }
    double scale = pow(rl->h, rl->beta) / tgamma(rl->beta);
    for (int a = 0; a < 3; a++) {
        double acc = 0.0;
        for (long j = 0; j <= n; j++) {
            long m = n - j;
            acc += rl->wa[m] * rl->hist[6 * j + a] + rl->wb[m] * rl->hist[6 * j + 3 + a];
        }
        out[a] = scale * acc;
    }
    rl->n = n + 1;
    return 0;
}

void rl_write(const RLIntegral *rl, Writer *w) {
    w_long(w, rl->n);
    w_doubles(w, rl->hist, (size_t)(6 * rl->n));
}

const char *rl_read(RLIntegral *rl, const fmi2CallbackFunctions *cb, Reader *r) {
    long n = r_long(r);
    if (r->failed || n < 0) return "state truncated (integral)";
    const char *err = grow(cb, &rl->hist, &rl->cap, n, 6);
    if (!err && n > 0) err = full_weights(rl, cb, n - 1);
    if (err) return err;
    r_doubles(r, rl->hist, (size_t)(6 * n));
    if (r->failed) return "state truncated (history)";
    rl->n = n;
    return 0;
}
