/* Byte buffers for FMU states: a growable writer and a bounds-checked reader.
 *
 * The FMU state (fmi2GetFMUstate) is the serialised instance, so getting,
 * setting, serialising and de-serialising share one code path.
 */
#ifndef FOMUAV_BUFFER_H
#define FOMUAV_BUFFER_H

#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    const fmi2CallbackFunctions *cb;
    unsigned char *data;
    size_t size, cap;
    int failed; /* allocation failed */
} Writer;

typedef struct {
    const unsigned char *data;
    size_t size, pos;
    int failed; /* read past the end */
} Reader;

void *fomuav_alloc(const fmi2CallbackFunctions *cb, size_t bytes);
void fomuav_free(const fmi2CallbackFunctions *cb, void *p);

void w_bytes(Writer *w, const void *p, size_t n);
void w_long(Writer *w, long v);
void w_doubles(Writer *w, const double *p, size_t n);

void r_bytes(Reader *r, void *p, size_t n);
long r_long(Reader *r);
void r_doubles(Reader *r, double *p, size_t n);

#endif
