#pragma once
/// @file
/// The two kinds of failure the library reports by exception. A solver that
/// falls short reports through its summary instead, never by exception.

#include <stdexcept>
#include <string>

namespace shellnewton {

/// Bad input: an unreadable or malformed file, meshes that do not fit
/// together, an invalid parameter. The message is one line that names the
/// file (where there is one) and the problem. The command line exits with 1.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A broken invariant inside the library (a bug). The command line exits with 3.
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace detail {
[[noreturn]] inline void check_failed(const char* condition, const char* file, int line) {
  throw InternalError(std::string(file) + ":" + std::to_string(line) + ": check failed: " + condition);
}
}  // namespace detail

}  // namespace shellnewton

/// Checks an internal invariant; throws InternalError with file:line when it fails.
#define SHELLNEWTON_CHECK(condition) \
  ((condition) ? static_cast<void>(0) : ::shellnewton::detail::check_failed(#condition, __FILE__, __LINE__))
