/* Generated from fomuav_link/fractional by _ckernel.render_constants_header(): do not edit. */
#ifndef FOMUAV_FRAC_CONSTANTS_H
#define FOMUAV_FRAC_CONSTANTS_H

#define FK_N_NEAR 10 /* soe.py N_NEAR: near-field steps treated exactly */
#define FK_SERIES_FROM 4 /* kernels.py _SERIES_FROM: lags from which weights use the series */
#define FK_SERIES_TERMS 40 /* kernels.py _SERIES_TERMS: highest power of 1/m kept */
#define FK_PHI_TERMS 20 /* kernels.py _PHI_TERMS: terms of the phi series */
#define FK_PHI_SERIES_BELOW 1.0 /* kernels.py _PHI_SERIES_BELOW */
#define FK_SOE_SPARE 64 /* memory.py _SPARE: free record slots below the near window */
#define FK_MAX_TERMS 4 /* _ckernel.py MAX_TERMS: sinusoid terms per signal axis */
#define FK_MAX_PAYLOAD 8 /* _ckernel.py MAX_PAYLOAD: payload breakpoints per vehicle */

#endif
