#pragma once
/// @file
/// Second-order jets over a handful of scalar invariants: a value with its
/// gradient and Hessian, combined by the chain rule. The kernels write each
/// energy density as a short formula in a few invariants (Gram entries,
/// II differences) and lift it to positions with an explicit Jacobian, so the
/// jets stay tiny (N = 6) and cheap.

#include <cmath>

#include "stencil.h"

namespace shellnewton::kernels {

template <int N>
struct Jet {
  double v = 0.0;
  Vec<N> g = Vec<N>::Zero();
  Mat<N, N> h = Mat<N, N>::Zero();

  static Jet constant(double value) {
    Jet j;
    j.v = value;
    return j;
  }
  static Jet variable(int index, double value) {
    Jet j;
    j.v = value;
    j.g[index] = 1.0;
    return j;
  }
};

template <int N>
Jet<N> operator+(Jet<N> a, const Jet<N>& b) {
  a.v += b.v;
  a.g += b.g;
  a.h += b.h;
  return a;
}
template <int N>
Jet<N> operator-(Jet<N> a, const Jet<N>& b) {
  a.v -= b.v;
  a.g -= b.g;
  a.h -= b.h;
  return a;
}
template <int N>
Jet<N> operator*(double s, Jet<N> a) {
  a.v *= s;
  a.g *= s;
  a.h *= s;
  return a;
}
template <int N>
Jet<N> operator*(const Jet<N>& a, const Jet<N>& b) {
  Jet<N> r;
  r.v = a.v * b.v;
  r.g = a.v * b.g + b.v * a.g;
  r.h = a.v * b.h + b.v * a.h + a.g * b.g.transpose() + b.g * a.g.transpose();
  return r;
}

/// f(a) for a scalar function with derivatives f1 = f'(a.v), f2 = f''(a.v).
template <int N>
Jet<N> compose(const Jet<N>& a, double f, double f1, double f2) {
  Jet<N> r;
  r.v = f;
  r.g = f1 * a.g;
  r.h = f1 * a.h + f2 * a.g * a.g.transpose();
  return r;
}
template <int N>
Jet<N> log(const Jet<N>& a) {
  return compose(a, std::log(a.v), 1.0 / a.v, -1.0 / (a.v * a.v));
}
/// a^p for a > 0.
template <int N>
Jet<N> pow(const Jet<N>& a, double p) {
  const double f = std::pow(a.v, p);
  return compose(a, f, p * f / a.v, p * (p - 1.0) * f / (a.v * a.v));
}

}  // namespace shellnewton::kernels
