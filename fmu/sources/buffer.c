/* Byte buffers for FMU states (see buffer.h). Memory comes from the master's callbacks. */
#include "buffer.h"

void *fomuav_alloc(const fmi2CallbackFunctions *cb, size_t bytes) {
    if (bytes == 0) bytes = 1;
    return cb->allocateMemory(bytes, 1); /* zero-initialised (calloc semantics) */
}

void fomuav_free(const fmi2CallbackFunctions *cb, void *p) {
    if (p) cb->freeMemory(p);
}

void w_bytes(Writer *w, const void *p, size_t n) {
    if (w->failed) return;
    if (w->size + n > w->cap) {
        size_t cap = w->cap ? w->cap : 1024;
        while (cap < w->size + n) cap *= 2;
        unsigned char *d = (unsigned char *)fomuav_alloc(w->cb, cap);
        if (!d) {
            w->failed = 1;
            return;
        }
        if (w->data) {
            memcpy(d, w->data, w->size);
            fomuav_free(w->cb, w->data);
        }
        w->data = d;
        w->cap = cap;
    }
    memcpy(w->data + w->size, p, n);
    w->size += n;
}

void w_long(Writer *w, long v) { w_bytes(w, &v, sizeof v); }

void w_doubles(Writer *w, const double *p, size_t n) { w_bytes(w, p, n * sizeof(double)); }

void r_bytes(Reader *r, void *p, size_t n) {
    if (r->failed || r->pos + n > r->size) {
        r->failed = 1;
        memset(p, 0, n);
        return;
    }
    memcpy(p, r->data + r->pos, n);
    r->pos += n;
}

long r_long(Reader *r) {
    long v = 0;
    r_bytes(r, &v, sizeof v);
    return v;
}

void r_doubles(Reader *r, double *p, size_t n) { r_bytes(r, p, n * sizeof(double)); }
