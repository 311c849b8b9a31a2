// Portable seeded random numbers for the synthetic world (splitmix64 and
// Box-Muller): the same seed gives the same world on every platform, which
// std:: distributions do not promise.
#ifndef NFDT_CORE_SYNTH_RANDOM_H_
#define NFDT_CORE_SYNTH_RANDOM_H_

#include <cmath>
#include <cstdint>

namespace nfdt::synth {

class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed * 0x9E3779B97F4A7C15ull + 1) {}
  // Derives a stream from a seed and a label. Streams of different labels
  // are independent; streams of one label from seeds that differ only in
  // their low bits are not (Rng(s + 1) is Rng(s) one draw on, and the label
  // is XORed in): seeds meant to give unrelated draws of the same label
  // must differ in their high bits (TestWorldPeopleSeed). Kept as it is:
  // every world, and the default model's, is made from it.
  static Rng Stream(uint64_t seed, uint64_t label) {
    Rng r(seed ^ (label * 0xD1B54A32D192ED03ull));
    r.Next();
    return r;
  }
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1).
  double Uniform() { return (Next() >> 11) * (1.0 / 9007199254740992.0); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Integer in [0, n).
  int Below(int n) { return static_cast<int>(Uniform() * n); }
  double Normal() {
    double u1 = Uniform();
    if (u1 < 1e-300) u1 = 1e-300;
    return std::sqrt(-2.0 * std::log(u1)) *
           std::cos(6.283185307179586 * Uniform());
  }

 private:
  uint64_t state_;
};

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_RANDOM_H_
