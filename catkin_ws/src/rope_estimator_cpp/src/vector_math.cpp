#include "rope_estimator_cpp/vector_math.h"

#include <cmath>

#ifdef ROPE_ESTIMATOR_LIBMVEC
// glibc declares its SIMD variants only under -ffast-math; declaring them here lets GCC call
// _ZGVbN2v_exp and friends from the loops below (with -O3 -fno-math-errno) without fast maths.
extern "C" {
__attribute__((simd("notinbranch"))) double exp(double) noexcept;
__attribute__((simd("notinbranch"))) double log(double) noexcept;
}
#endif

namespace rope_estimator_cpp {

void scaledExp(const double* in, double scale, double* out, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) out[i] = std::exp(scale * in[i]);
}

void logArray(const double* in, double* out, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) out[i] = std::log(in[i]);
}

}  // namespace rope_estimator_cpp
