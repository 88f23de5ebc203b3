// dfp on the plate (small_scenes()[0]) reaches Newton's path energy within
// 1e-6 relative: ~25 000 iterations, too slow for backend_interface_test.

#include <gtest/gtest.h>

#include "solver_support.h"

namespace shellnewton::test_support {
namespace {

TEST(QuasiNewtonSlow, DfpReachesNewtonsPathEnergyOnThePlate) {
  const BackendCase dfp = backend_case("dfp");
  const SmallScene plate = small_scenes()[0];
  ASSERT_EQ(plate.label, dfp.slow_scene);
  PathEnergy e = make_energy(plate.scene, plate.steps);
  expect_agrees_with_newton(dfp, e, plate.label);
}

}  // namespace
}  // namespace shellnewton::test_support
