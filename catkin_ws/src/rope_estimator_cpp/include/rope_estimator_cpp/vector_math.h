// exp and log over arrays, for the per-pixel work of the renderer and the loss. Built with
// libmvec (glibc's SIMD maths, at most 4 ulp off the scalar functions) where CMake finds it on
// x86-64, so that these loops run two or four values at a time; elsewhere the scalar functions.
#pragma once

#include <cstddef>

namespace rope_estimator_cpp {

/// out[i] = exp(scale * in[i]) for i < n (in and out may be the same array).
void scaledExp(const double* in, double scale, double* out, std::size_t n);

/// out[i] = log(in[i]) for i < n.
void logArray(const double* in, double* out, std::size_t n);

}  // namespace rope_estimator_cpp
