/* Counter-based gaussian noise, identical to components/noise.py (same bits, same doubles).
 *
 * API (all static inline, no state, no global RNG):
 *   uint64_t noise_bits(uint64_t seed, uint64_t step, uint64_t index)
 *       64 random bits: splitmix64(splitmix64(splitmix64(seed) ^ step) ^ index)
 *   double noise_uniform(uint64_t seed, uint64_t step, uint64_t index)
 *       uniform in the open interval (0, 1): ((bits >> 12) * 2 + 1) * 2^-53
 *   double noise_gauss(uint64_t seed, uint64_t step, uint64_t index)
 *       standard normal (Box-Muller, cosine branch) from the uniforms at 2 index and
 *       2 index + 1: sqrt(-2 log u1) cos(2 pi u2)
 *
 * A draw is a pure function of (seed, step, index): `step` is the communication step
 * (ModelInstance.step), `index` the element (and, for several noise sources in one model,
 * an offset chosen by the model). Compile without -ffast-math and with -ffp-contract=off so
 * the doubles equal Python's math module on the same libm.
 */
#ifndef ZNN_NOISE_H
#define ZNN_NOISE_H

#include <math.h>
#include <stdint.h>

#define NOISE_TWO_PI 6.283185307179586  /* the double nearest 2 pi (= 2.0 * math.pi) */

static inline uint64_t noise_mix(uint64_t x)
{
    uint64_t z = x + 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static inline uint64_t noise_bits(uint64_t seed, uint64_t step, uint64_t index)
{
    return noise_mix(noise_mix(noise_mix(seed) ^ step) ^ index);
}

static inline double noise_uniform(uint64_t seed, uint64_t step, uint64_t index)
{
    return (double)((noise_bits(seed, step, index) >> 12) * 2 + 1) * 0x1p-53;
}

static inline double noise_gauss(uint64_t seed, uint64_t step, uint64_t index)
{
    double u1 = noise_uniform(seed, step, 2 * index);
    double u2 = noise_uniform(seed, step, 2 * index + 1);
    return sqrt(-2.0 * log(u1)) * cos(NOISE_TWO_PI * u2);
}

#endif
