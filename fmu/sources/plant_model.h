/* The fractional-order translational UAV plant of SPEC section 2, one vehicle.
 *
 * C transcription of fomuav_link/model (plant.py, actuator.py, payload.py,
 * signals.py); the formulas and their order are in plant_model.c.
 */
#ifndef FOMUAV_PLANT_MODEL_H
#define FOMUAV_PLANT_MODEL_H

#include "fmi2Functions.h"
#include "rl_integral.h"
#include "variables.h"

typedef struct {
    /* every variable, indexed by value reference (variables.h) */
    fmi2Real r[N_REAL];
    fmi2Integer i[N_INTEGER];
    fmi2Boolean b[N_BOOLEAN];
    /* state */
    int started; /* plant_start succeeded: integrals exist */
    long j;      /* internal step index, t_j = j * h */
    double x[3], v[3];
    RLIntegral ix, iv; /* x = x0 + I^a[v], v = v0 + I^a[acc] */
} Plant;

/* Default start values of every variable (as in the modelDescription). */
void plant_defaults(Plant *p);
/* Check the parameters, build the integrals, set the state and outputs at t = 0.
 * stop_time > 0 is used when soe_horizon is 0. Returns 0 or writes a message to msg. */
int plant_start(Plant *p, const fmi2CallbackFunctions *cb, double stop_time, char *msg, size_t len);
/* Take nsub internal steps from step index p->j, holding the inputs u_c. Returns 0 or a message. */
int plant_advance(Plant *p, const fmi2CallbackFunctions *cb, long nsub, char *msg, size_t len);
void plant_free(Plant *p, const fmi2CallbackFunctions *cb);
/* The order alpha actually used (fixed at compile time in the integer-order variant). */
double plant_alpha(const Plant *p);

void plant_write(const Plant *p, Writer *w);
/* Restore a state written by plant_write into a plant (any prior state is freed). */
int plant_read(Plant *p, const fmi2CallbackFunctions *cb, Reader *r, char *msg, size_t len);

#endif
