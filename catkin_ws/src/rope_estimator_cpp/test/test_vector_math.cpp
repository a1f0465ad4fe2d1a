// Tests of rope_estimator_cpp/vector_math.h: the array exp and log (libmvec where built with it)
// against the scalar functions.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "rope_estimator_cpp/vector_math.h"

namespace rope_estimator_cpp {
namespace {

TEST(VectorMathTest, ArrayExpAndLogMatchTheScalarFunctions) {
  // Odd lengths too: the vector loops have remainders.
  for (const std::size_t n : {1u, 2u, 7u, 1001u}) {
    std::vector<double> d2(n), p(n), q(n), logs(n);
    for (std::size_t i = 0; i < n; ++i) {
      d2[i] = 20.0 * i / n;                // squared distances in sigma^2 units
      q[i] = 1e-6 + (1.0 - 2e-6) * i / n;  // the loss's q in (0, 1]
    }
    scaledExp(d2.data(), -1.0, p.data(), n);
    logArray(q.data(), logs.data(), n);
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_NEAR(p[i], std::exp(-d2[i]), 1e-14 * std::exp(-d2[i])) << i;
      EXPECT_NEAR(logs[i], std::log(q[i]), 1e-14 * std::max(1.0, std::abs(std::log(q[i])))) << i;
    }
  }
  std::vector<double> same = {0.0, 1.0, 4.0};
  scaledExp(same.data(), -0.5, same.data(), same.size());  // in place
  EXPECT_NEAR(same[2], std::exp(-2.0), 1e-15);
}

}  // namespace
}  // namespace rope_estimator_cpp
