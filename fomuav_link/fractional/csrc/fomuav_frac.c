/* The fractional memory kernel (see fomuav_frac.h for the layouts and the arithmetic). */
#include "fomuav_frac.h"

#include <math.h>
#include <string.h>

#define FK_VERSION 2

int64_t fk_version(void) { return FK_VERSION; }

int64_t fk_sizeof_vehicle(void) { return (int64_t)sizeof(FkVehicle); }

int64_t fk_sizeof_law(void) { return (int64_t)sizeof(FkLaw); }

/* S of samples [p_start, p_end) into out[0 ..): rows in order, each added to every sample (the
   order of the additions of one sample is that of the header; the inner loop is contiguous) */
static void lagged_range(const FkSoe *h, int64_t p_start, int64_t p_end, double *out) {
    const int64_t M = h->M, C = h->C, P = h->P, L = h->L, n = p_end - p_start;
    const double *win = h->buf + h->state[0] * C * P + p_start;
    if (M + L == 0) {
        for (int64_t q = 0; q < n; q++) out[q] = 0.0;
        return;
    }
    for (int64_t m = 0; m < M; m++) {
        const double *r = win + m * C * P;
        const double w0 = h->W[m * C];
        if (C == 2) { /* the trapezoid's two channels, the common case */
            const double w1 = h->W[m * C + 1];
            if (m == 0)
                for (int64_t q = 0; q < n; q++) out[q] = w0 * r[q] + w1 * r[P + q];
            else
                for (int64_t q = 0; q < n; q++) out[q] = out[q] + (w0 * r[q] + w1 * r[P + q]);
            continue;
        }
        for (int64_t q = 0; q < n; q++) {
            double t = w0 * r[q];
            for (int64_t c = 1; c < C; c++) t = t + h->W[m * C + c] * r[c * P + q];
            out[q] = m == 0 ? t : out[q] + t;
        }
    }
    for (int64_t l = 0; l < L; l++) {
        const double *Hl = h->H + l * P + p_start;
        if (M == 0 && l == 0)
            for (int64_t q = 0; q < n; q++) out[q] = Hl[q];
        else
            for (int64_t q = 0; q < n; q++) out[q] = out[q] + Hl[q];
    }
}

void fk_soe_lagged(const FkSoe *h, int64_t P1, double *out) { lagged_range(h, 0, P1, out); }

double *fk_soe_slot(FkSoe *h) {
    const int64_t M = h->M, CP = h->C * h->P;
    if (M == 0) return h->buf; /* a scratch slot: the record goes straight into the modes */
    if (h->state[0] == 0) {   /* move the window back up */
        memmove(h->buf + h->R * CP, h->buf, (size_t)(M * CP) * sizeof(double));
        h->state[0] = h->R;
    }
    return h->buf + (h->state[0] - 1) * CP;
}

void fk_soe_commit(FkSoe *h) {
    const int64_t M = h->M, C = h->C, P = h->P, L = h->L;
    if (L) {
        const double *old = M ? h->buf + (h->state[0] + M - 1) * C * P : h->buf;
        for (int64_t l = 0; l < L; l++) {
            const double E = h->E[l];
            double *Hl = h->H + l * P;
            const double f0 = h->F[l];
            if (C == 2) {
                const double f1 = h->F[L + l];
                for (int64_t p = 0; p < P; p++) Hl[p] = Hl[p] * E + (f0 * old[p] + f1 * old[P + p]);
                continue;
            }
            for (int64_t p = 0; p < P; p++) {
                double x = f0 * old[p];
                for (int64_t c = 1; c < C; c++) x = x + h->F[c * L + l] * old[c * P + p];
                Hl[p] = Hl[p] * E + x;
            }
        }
    }
    if (M) h->state[0] -= 1;
    h->state[1] += 1;
}

static int all_finite(const double *x, int64_t n) {
    for (int64_t i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* out = (w0a a + w0b b) + S: the RL step's value, nothing committed */
static void rl_out(const FkSoe *h, double w0a, double w0b, const double *a, const double *b, double *out) {
    fk_soe_lagged(h, h->P, out);
    for (int64_t p = 0; p < h->P; p++) out[p] = (w0a * a[p] + w0b * b[p]) + out[p];
}

/* record (a, b) of an RL step and commit it */
static void commit_record(FkSoe *h, const double *a, const double *b) {
    double *slot = fk_soe_slot(h);
    memcpy(slot, a, (size_t)h->P * sizeof(double));
    memcpy(slot + h->P, b, (size_t)h->P * sizeof(double));
    fk_soe_commit(h);
}

int fk_rl_step(FkSoe *h, double w0a, double w0b, const double *a, const double *b, double *out) {
    rl_out(h, w0a, w0b, a, b, out);
    if (!all_finite(out, h->P)) return 1;
    commit_record(h, a, b);
    return 0;
}

int fk_l1_step(FkSoe *h, double w0, const double *y, double *last, double *out) {
    const int64_t P = h->P;
    fk_soe_lagged(h, P, out);
    for (int64_t p = 0; p < P; p++) out[p] = w0 * (y[p] - last[p]) + out[p];
    if (!all_finite(out, P)) return 1;
    double *slot = fk_soe_slot(h);
    for (int64_t p = 0; p < P; p++) slot[p] = y[p] - last[p];
    fk_soe_commit(h);
    memcpy(last, y, (size_t)P * sizeof(double));
    return 0;
}

void fk_cascade_soe(FkSoe *h, int64_t S, double w0a, double w0b, const double *f, const double *y0,
                    const double *z0, double *y, double *z, double *scratch) {
    const int64_t P = h->P, P1 = P / 2;
    for (int64_t i = 0; i < S; i++) {
        const double *fa = f + i * P1, *fb = fa + P1;
        const int last = i == S - 1;
        double *slot = fk_soe_slot(h); /* (2, P): (f_i | y_j), (f_{i+1} | y_{j+1}) */
        lagged_range(h, 0, last ? P : P1, scratch);
        for (int64_t p = 0; p < P1; p++) {
            const double yn = y0[p] + ((w0a * fa[p] + w0b * fb[p]) + scratch[p]);
            if (last) z[p] = z0[p] + ((w0a * y[p] + w0b * yn) + scratch[P1 + p]);
            slot[p] = fa[p];
            slot[P1 + p] = y[p];
            slot[P + p] = fb[p];
            slot[P + P1 + p] = yn;
            y[p] = yn;
        }
        fk_soe_commit(h);
    }
}

double fk_signal(const FkVehicle *v, int sig, int axis, double t) {
    double acc = 0.0;
    for (int64_t k = 0; k < v->n_terms[sig][axis]; k++) {
        const double arg = v->omega[sig][axis][k] * t + v->phase[sig][axis][k];
        acc = acc + v->amp[sig][axis][k] * (v->is_cos[sig][axis][k] ? cos(arg) : sin(arg));
    }
    return acc;
}

double fk_total_mass(const FkVehicle *v, double t) {
    double p = 0.0;
    for (int64_t b = 0; b < v->n_payload; b++) {
        const double tb = v->pay_t[b], mass = v->pay_mass[b], ramp = v->pay_ramp[b];
        const double end = tb + ramp;
        if (t >= end)
            p = mass;
        else if (ramp > 0.0 && t >= tb)
            p = p + (mass - p) * ((t - tb) / ramp);
    }
    return v->m_u + p;
}

void fk_acceleration(const FkVehicle *v, double g, const double uc[3], double t, double acc[3], double u[3],
                     int64_t sat[3], double *m) {
    *m = fk_total_mass(v, t);
    for (int a = 0; a < 3; a++) {
        const double raw = v->eff[a] * uc[a] + fk_signal(v, 0, a, t);
        const double lo = v->lower[a], hi = v->upper[a];
        const double c = raw > lo ? raw : lo; /* numpy maximum, then minimum (no NaN here) */
        u[a] = c < hi ? c : hi;
        sat[a] = (raw < lo) || (raw > hi);
        acc[a] = (u[a] + fk_signal(v, 1, a, t)) / *m;
    }
    acc[2] = acc[2] - g;
}

void fk_plant_acc(const FkVehicle *veh, int64_t n, double g, const double *uc, int64_t j0, int64_t S, double h,
                  double *acc, double *u_last, int64_t *sat_last, double *m_last) {
    for (int64_t i = 0; i <= S; i++) {
        const double t = (double)(j0 + i) * h;
        for (int64_t r = 0; r < n; r++) {
            double u[3], m;
            int64_t sat[3];
            fk_acceleration(veh + r, g, uc + 3 * r, t, acc + (i * n + r) * 3, u, sat, &m);
            if (i == S) {
                for (int a = 0; a < 3; a++) {
                    u_last[3 * r + a] = u[a];
                    sat_last[3 * r + a] = sat[a];
                }
                m_last[r] = m;
            }
        }
    }
}

double fk_pairwise_sum(const double *t, int64_t n) {
    if (n < 8) {
        double res = 0.0;
        for (int64_t i = 0; i < n; i++) res += t[i];
        return res;
    }
    if (n <= 128) {
        double r[8];
        for (int k = 0; k < 8; k++) r[k] = t[k];
        int64_t i;
        for (i = 8; i < n - (n % 8); i += 8)
            for (int k = 0; k < 8; k++) r[k] += t[i + k];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += t[i];
        return res;
    }
    int64_t n2 = n / 2;
    n2 -= n2 % 8;
    return fk_pairwise_sum(t, n2) + fk_pairwise_sum(t + n2, n - n2);
}

void fk_full_lagged(int64_t C, int64_t P1, int64_t n, const double *rec, int64_t sc, int64_t sp, int64_t sj,
                    const double *W0, const double *W1, double *scratch, double *out) {
    for (int64_t p = 0; p < P1; p++) {
        const double *r = rec + p * sp;
        if (C == 2)
            for (int64_t j = 0; j < n; j++) scratch[j] = r[j * sj] * W0[n - j] + r[sc + j * sj] * W1[n - j];
        else
            for (int64_t j = 0; j < n; j++) scratch[j] = r[j * sj] * W0[n - j]; /* record j has lag n - j */
        out[p] = fk_pairwise_sum(scratch, n);
    }
}

/* ------------------------------------------------------------------ the containment law */

static double np_sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : (x == 0.0 ? 0.0 : x)); }

static double np_clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

int fk_law_step(const FkLaw *L, const double *e, const double *ev, double *u, double *s, double *nn, double *ie,
                double *rate_w, double *w_next, double *rate_m, double *m_next) {
    const int64_t n = L->n, P = 3 * n, C = L->C;
    if (!all_finite(e, P) || !all_finite(ev, P)) return 1;
    rl_out(L->surf, L->s_w0a, L->s_w0b, L->last_e, e, ie);
    for (int64_t p = 0; p < P; p++) {
        const double sig = np_sign(e[p]) * pow(fabs(e[p]), L->rho);
        double sp = (ie[p] + L->l1 * e[p]) + L->l2 * sig;
        if (L->with_velocity) sp = ev[p] + sp;
        s[p] = sp;
        const double sw = L->boundary ? np_clip(sp / L->phi, -1.0, 1.0) : np_sign(sp);
        u[p] = (-L->m[p / 3]) * ((L->k1 * sp) + (L->k2 * sw));
    }
    if (C > 0) {
        double *z = L->scratch, *phi = L->scratch + 6;
        for (int64_t i = 0; i < n; i++) {
            for (int j = 0; j < 3; j++) {
                z[j] = e[3 * i + j] / L->span;
                z[3 + j] = ev[3 * i + j] / L->span;
            }
            for (int64_t c = 0; c < C; c++) {
                double dd[6];
                for (int j = 0; j < 6; j++) {
                    const double d = z[j] - L->centres[6 * c + j];
                    dd[j] = d * d;
                }
                phi[c] = exp((-fk_pairwise_sum(dd, 6)) * L->inv_w2);
            }
            for (int j = 0; j < 3; j++) {
                const double *wr = L->w + (3 * i + j) * C;
                double *rr = rate_w + (3 * i + j) * C;
                for (int64_t c = 0; c < C; c++) rr[c] = wr[c] * phi[c]; /* the products, summed below */
                nn[3 * i + j] = fk_pairwise_sum(rr, C);
                u[3 * i + j] = u[3 * i + j] - nn[3 * i + j];
                for (int64_t c = 0; c < C; c++) rr[c] = L->nn_coef * (s[3 * i + j] * phi[c]);
            }
        }
        rl_out(L->wts, L->w_w0a, L->w_w0b, rate_w, rate_w, w_next); /* a held rate */
        for (int64_t q = 0; q < P * C; q++) w_next[q] = L->w0[q] + w_next[q];
    } else {
        for (int64_t p = 0; p < P; p++) nn[p] = 0.0;
    }
    for (int64_t i = 0; i < n; i++) u[3 * i + 2] = u[3 * i + 2] + L->m[i] * L->g;
    if (L->adapt_mass) {
        for (int64_t i = 0; i < n; i++) {
            double r = L->mass_coef * s[3 * i + 2];
            if (L->project && ((L->m[i] >= L->upper && r > 0.0) || (L->m[i] <= L->lower && r < 0.0))) r = 0.0;
            rate_m[i] = r;
        }
        rl_out(L->mass, L->m_w0a, L->m_w0b, rate_m, rate_m, m_next);
        for (int64_t i = 0; i < n; i++) {
            m_next[i] = L->m0[i] + m_next[i];
            if (L->project) m_next[i] = np_clip(m_next[i], L->lower, L->upper);
        }
    }
    if (!all_finite(ie, P) || !all_finite(u, P) || !all_finite(s, P)) return 1;
    if (C > 0 && !all_finite(w_next, P * C)) return 1;
    if (L->adapt_mass && !all_finite(m_next, n)) return 1;
    commit_record(L->surf, L->last_e, e);
    if (C > 0) commit_record(L->wts, rate_w, rate_w);
    if (L->adapt_mass) commit_record(L->mass, rate_m, rate_m);
    return 0;
}
