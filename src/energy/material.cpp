#include <cmath>
#include <cstdio>
#include <shellnewton/energy.h>
#include <shellnewton/errors.h>
#include <string>

namespace shellnewton {

void Material::validate() const {
  auto fail = [](const char* name, double value, const char* rule) {
    char text[32];
    std::snprintf(text, sizeof text, "%.17g", value);
    throw InputError(std::string("invalid parameter ") + name + " = " + text + ": must be " + rule);
  };
  if (!std::isfinite(lambda) || lambda <= 0) fail("lambda", lambda, "finite and > 0");
  if (!std::isfinite(mu) || mu <= 0) fail("mu", mu, "finite and > 0");
  if (!std::isfinite(eta) || eta < 0) fail("eta", eta, "finite and >= 0");
}

}  // namespace shellnewton
