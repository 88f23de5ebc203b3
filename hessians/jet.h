#pragma once
/// @file
/// Jets over a handful of scalar invariants: a value with its gradient and,
/// when `Second`, its Hessian, combined by the chain rule. The kernels write
/// each energy density once, as a short formula in a few invariants (Gram
/// entries, II differences) templated over the scalar, and lift it to
/// positions with an explicit Jacobian; so the jets stay tiny (N = 6). Plain
/// doubles give the value alone at no extra cost.

#include <cmath>

#include "stencil.h"

namespace shellnewton::kernels {

template <int N, bool Second = true>
struct Jet {
  double v;  // left uninitialised: every operation below writes v, g and (if Second) h
  Vec<N> g;
  Mat<N, N> h;

  static Jet variable(int index, double value) {
    Jet j;
    j.v = value;
    j.g.setZero();
    j.g[index] = 1.0;
    if constexpr (Second) j.h.setZero();
    return j;
  }
};

template <int N, bool S>
Jet<N, S> operator+(Jet<N, S> a, const Jet<N, S>& b) {
  a.v += b.v;
  a.g += b.g;
  if constexpr (S) a.h += b.h;
  return a;
}
template <int N, bool S>
Jet<N, S> operator-(Jet<N, S> a, const Jet<N, S>& b) {
  a.v -= b.v;
  a.g -= b.g;
  if constexpr (S) a.h -= b.h;
  return a;
}
template <int N, bool S>
Jet<N, S> operator*(double s, Jet<N, S> a) {
  a.v *= s;
  a.g *= s;
  if constexpr (S) a.h *= s;
  return a;
}
template <int N, bool S>
Jet<N, S> operator*(const Jet<N, S>& a, const Jet<N, S>& b) {
  Jet<N, S> r;
  r.v = a.v * b.v;
  r.g = a.v * b.g + b.v * a.g;
  if constexpr (S) {
    r.h.noalias() = a.v * b.h + b.v * a.h;
    r.h.noalias() += a.g * b.g.transpose();
    r.h.noalias() += b.g * a.g.transpose();
  }
  return r;
}

/// f(a) for a scalar function with derivatives f1 = f'(a.v), f2 = f''(a.v).
template <int N, bool S>
Jet<N, S> compose(const Jet<N, S>& a, double f, double f1, double f2) {
  Jet<N, S> r;
  r.v = f;
  r.g = f1 * a.g;
  if constexpr (S) {
    r.h.noalias() = f1 * a.h;
    r.h.noalias() += f2 * a.g * a.g.transpose();
  }
  return r;
}
template <int N, bool S>
Jet<N, S> log(const Jet<N, S>& a) {
  return compose(a, std::log(a.v), 1.0 / a.v, -1.0 / (a.v * a.v));
}
/// log(1 + a) for a > −1.
template <int N, bool S>
Jet<N, S> log1p(const Jet<N, S>& a) {
  const double inv = 1.0 / (1.0 + a.v);
  return compose(a, std::log1p(a.v), inv, -inv * inv);
}
/// a^p for a > 0.
template <int N, bool S>
Jet<N, S> pow(const Jet<N, S>& a, double p) {
  const double f = std::pow(a.v, p);
  return compose(a, f, p * f / a.v, p * (p - 1.0) * f / (a.v * a.v));
}

}  // namespace shellnewton::kernels
