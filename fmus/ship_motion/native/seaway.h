/*
 * seaway.h -- irregular seas of dualcrane.seaway in C: Pierson-Moskowitz and JONSWAP
 * spectra, the 99 % energy band (quad + brentq as scipy does them, see quadpack.h), RAO
 * tables (CSV, linear interpolation of amplitude and unwrapped phase as np.interp /
 * np.unwrap), and the seeded random-phase realization.
 *
 * Random numbers: the documented generator SEAWAY_RNG, identical in the Python core
 * (dualcrane.core.motion.seaway.splitmix64, SeawayRng): splitmix64 with state = seed
 * (mod 2^64); each draw
 *     state += 0x9E3779B97F4A7C15
 *     z = state; z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9
 *                z = (z ^ (z >> 27)) * 0x94D049BB133111EB;  z ^= z >> 31     (mod 2^64)
 *     u = (z >> 11) * 2^-53                                   (in [0, 1), exact)
 * consumed in this order: u_0 .. u_{N-1} (frequency jitter of the N components), then
 * v_0 .. v_{N-1} (phases phi_k = 2 pi v_k).
 */
#ifndef SHIP_SEAWAY_H
#define SHIP_SEAWAY_H

#include <stdint.h>

#include "ship_util.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SEAWAY_G 9.81
#define SEAWAY_JONSWAP 0
#define SEAWAY_PM 1

typedef struct {
    int kind;            /* SEAWAY_JONSWAP or SEAWAY_PM */
    double hs, tp, gamma;
    double sigma_low, sigma_high;
    double norm;         /* JONSWAP normalization A (1 for PM) */
} SeaSpectrum;

/* JONSWAP (Jonswap(hs, tp, gamma), sigma 0.07 / 0.09, A by quadrature) or PM */
int sea_spectrum_init(SeaSpectrum *s, int kind, double hs, double tp, double gamma, ShipError *err);
double sea_spectrum_value(const SeaSpectrum *s, double omega); /* S(omega), m^2 s/rad */
double sea_spectrum_cumulative(const SeaSpectrum *s, double omega);
/* Spectrum.band(energy_fraction): 0, or -1 with err */
int sea_spectrum_band(const SeaSpectrum *s, double energy_fraction, double *lo, double *hi, ShipError *err);

typedef struct {
    int n;
    double *omega;                 /* n, rad/s increasing */
    double *amp[3], *phase[3];     /* per dof (surge, heave, pitch), SI */
    double *unwrapped[3];          /* np.unwrap(phase) */
    char *source;                  /* file name (messages) */
} SeaRAO;

/* RAO.from_csv(path): 0 or -1 with err (DataFileError, ...) */
int sea_rao_read(SeaRAO *r, const char *path, ShipError *err);
/* the same from CSV text in memory (the built-in example table) */
int sea_rao_parse(SeaRAO *r, const char *source, const char *text, unsigned long n, ShipError *err);
void sea_rao_free(SeaRAO *r);
/* RAO(dof, omega): interpolated amplitude and (unwrapped) phase; -1 + err outside */
int sea_rao_eval(const SeaRAO *r, int dof, double omega, double *amp, double *phase, ShipError *err);

/* the example table dualcrane/data/rao_box_barge.csv compiled in (rao_box_barge.h) */
extern const char SEA_EXAMPLE_RAO_CSV[];
extern const unsigned long SEA_EXAMPLE_RAO_CSV_LEN;
extern const char SEA_EXAMPLE_RAO_NAME[];

/* the generator (header comment) */
typedef struct {
    uint64_t state;
} SeaRng;
void sea_rng_seed(SeaRng *g, uint64_t seed);
uint64_t sea_rng_next(SeaRng *g);
double sea_rng_uniform(SeaRng *g); /* (z >> 11) * 2^-53 */

/* a realization: Seaway(spectrum, rao, n_components, seed, ramp_time) with the default
 * energy_fraction 0.99, jitter 1, all three dofs */
typedef struct {
    int n;
    double ramp_time, lo, hi, dw;
    double *omega, *amplitude, *phase; /* n each */
    /* 9 rows (value, first, second derivative of x, z, theta: row 3*order + dof) of
     * the matrix K of the Python core, split into the cos and the sin half: n each */
    double *kc[9], *ks[9];
    double *block;                     /* the one allocation behind all arrays */
} Seaway;

int seaway_init(Seaway *s, const SeaSpectrum *spec, const SeaRAO *rao, int n_components, uint64_t seed,
                double ramp_time, ShipError *err);
void seaway_free(Seaway *s);
int seaway_copy(Seaway *dst, const Seaway *src);
/* state: x, x', x'', z, z', z'', theta, theta', theta'' */
void seaway_evaluate(const Seaway *s, double t, double out[9]);
double seaway_elevation(const Seaway *s, double t);
/* the allocation block of s (3 + 18 arrays of n doubles) for serialization */
unsigned long seaway_block_len(int n);
int seaway_from_block(Seaway *s, int n); /* allocates s->block and sets the pointers */

#ifdef __cplusplus
}
#endif

#endif
