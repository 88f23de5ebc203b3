// dfp on the plate (small_scenes()[0]) reaches Newton's path energy within
// 1e-6 relative: ~25 000 iterations, too slow for quasi_newton_test.

#include <gtest/gtest.h>

#include "quasi_newton_support.h"

namespace shellnewton::test_support {
namespace {

TEST(QuasiNewtonSlow, DfpReachesNewtonsPathEnergyOnThePlate) {
  expect_newtons_path_energy(small_scenes()[0], Backend::kDfp);
}

}  // namespace
}  // namespace shellnewton::test_support
