// The multilevel hierarchy (include/shellnewton/multilevel.h): every level of
// the simultaneous decimation is a valid pair that keeps fixed vertices,
// boundaries and orientation; undoing every collapse gives back the input's
// faces; prolongation reproduces rigid and affine images of the start shell
// and carries a solved coarse path to a finite-energy fine one.

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

namespace shellnewton {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string data_file(const std::string& relative) { return std::string(SHELLNEWTON_DATA_DIR) + "/" + relative; }

struct Pair {
  std::string name;
  Topology topology;
  Vertices start, end;
  std::vector<int> fixed;
};

struct PairFiles {
  std::string name, start, end, fixed;  // fixed: empty for none
};

const std::vector<PairFiles>& bundled_pairs() {
  static const std::vector<PairFiles> pairs = {
      {"finger", "finger/finger0.ply", "finger/finger1.ply", "finger/finger_fixed.txt"},
      {"cactus", "cactus/cactus0.ply", "cactus/cactus1.ply", "cactus/cactus_fixed.txt"},
      {"plate", "plate/plate4SD.ply", "plate/plate4SD_rolledA.ply", ""},
      {"hemisphere", "hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply", "hemisphere/hemisphere_fixed.txt"},
  };
  return pairs;
}

Pair load(const PairFiles& files) {
  Pair pair;
  pair.name = files.name;
  const Mesh start = read_mesh(data_file(files.start));
  const Mesh end = read_mesh(data_file(files.end));
  pair.topology = build_topology(start.faces, static_cast<int>(start.vertices.rows()), files.start);
  pair.start = start.vertices;
  pair.end = end.vertices;
  if (!files.fixed.empty()) pair.fixed = read_vertex_indices(data_file(files.fixed), pair.topology.num_vertices);
  return pair;
}

DecimationOptions with_levels(int levels) {
  DecimationOptions options;
  options.levels = levels;
  return options;
}

/// A face as a key that keeps its orientation, whatever vertex it starts at.
std::array<int, 3> face_key(int a, int b, int c) {
  if (b < a && b < c) return {b, c, a};
  if (c < a && c < b) return {c, a, b};
  return {a, b, c};
}

std::set<std::array<int, 3>> face_set(const Faces& faces, const std::vector<int>& to_finest) {
  std::set<std::array<int, 3>> set;
  for (int f = 0; f < faces.rows(); ++f) {
    const auto at = [&](int i) { return to_finest[static_cast<std::size_t>(faces(f, i))]; };
    set.insert(face_key(at(0), at(1), at(2)));
  }
  return set;
}

std::vector<int> identity(int n) {
  std::vector<int> indices(static_cast<std::size_t>(n));
  std::iota(indices.begin(), indices.end(), 0);
  return indices;
}

Vertices vertex_normals(const Topology& topology, const Vertices& x) {
  Vertices normals = Vertices::Zero(x.rows(), 3);
  for (int f = 0; f < topology.num_faces(); ++f) {
    const Eigen::Vector3d a = x.row(topology.faces(f, 0)), b = x.row(topology.faces(f, 1)), c = x.row(topology.faces(f, 2));
    const Eigen::RowVector3d n = (b - a).cross(c - a).transpose();
    for (int i = 0; i < 3; ++i) normals.row(topology.faces(f, i)) += n;
  }
  return normals;
}

double smallest_angle_degrees(const Vertices& x, const Faces& faces, int f) {
  double smallest = 180.0;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d p = x.row(faces(f, i));
    const Eigen::Vector3d u = Eigen::Vector3d(x.row(faces(f, (i + 1) % 3))) - p;
    const Eigen::Vector3d w = Eigen::Vector3d(x.row(faces(f, (i + 2) % 3))) - p;
    smallest = std::min(smallest, std::acos(std::clamp(u.dot(w) / (u.norm() * w.norm()), -1.0, 1.0)) * 180.0 / kPi);
  }
  return smallest;
}

std::set<int> boundary_vertices(const Topology& topology) {
  std::set<int> vertices;
  for (int e : topology.boundary_edges) {
    vertices.insert(topology.edges(e, 0));
    vertices.insert(topology.edges(e, 1));
  }
  return vertices;
}

/// Connected components of the boundary edges (each boundary loop is one).
int boundary_loops(const Topology& topology) {
  std::vector<int> parent(static_cast<std::size_t>(topology.num_vertices));
  std::iota(parent.begin(), parent.end(), 0);
  const auto root = [&](int v) {
    while (parent[static_cast<std::size_t>(v)] != v) v = parent[static_cast<std::size_t>(v)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(v)])];
    return v;
  };
  for (int e : topology.boundary_edges) parent[static_cast<std::size_t>(root(topology.edges(e, 0)))] = root(topology.edges(e, 1));
  std::set<int> roots;
  for (int v : boundary_vertices(topology)) roots.insert(root(v));
  return static_cast<int>(roots.size());
}

class HierarchyTest : public ::testing::TestWithParam<std::tuple<std::size_t, int>> {
 protected:
  void SetUp() override { pair_ = load(bundled_pairs()[std::get<0>(GetParam())]); }
  int levels() const { return std::get<1>(GetParam()); }
  Pair pair_;
};

TEST_P(HierarchyTest, EveryLevelIsAValidPairThatKeepsFixedVerticesBoundariesAndOrientation) {
  const DecimationOptions options = with_levels(levels());
  const Hierarchy hierarchy = Hierarchy::build(pair_.topology, pair_.start, pair_.end, pair_.fixed, options);
  ASSERT_GE(hierarchy.num_levels(), 2) << pair_.name << " was not decimated at all";
  EXPECT_EQ(hierarchy.num_levels(), levels()) << pair_.name << ": fewer levels than asked for";
  const Level& finest = hierarchy.level(hierarchy.num_levels() - 1);
  EXPECT_EQ(finest.topology.faces, pair_.topology.faces);
  EXPECT_EQ(finest.start, pair_.start);
  EXPECT_EQ(finest.end, pair_.end);

  const std::set<std::array<int, 3>> finest_faces = face_set(pair_.topology.faces, identity(pair_.topology.num_vertices));
  const std::set<int> finest_boundary = boundary_vertices(pair_.topology);
  const std::array<Vertices, 2> finest_normals = {vertex_normals(pair_.topology, pair_.start),
                                                   vertex_normals(pair_.topology, pair_.end)};
  const int loops = boundary_loops(pair_.topology);

  for (int l = 0; l < hierarchy.num_levels(); ++l) {
    SCOPED_TRACE(pair_.name + " level " + std::to_string(l) + " of " + std::to_string(hierarchy.num_levels()));
    const Level& level = hierarchy.level(l);
    const int n = level.topology.num_vertices;
    ASSERT_EQ(level.start.rows(), n);
    ASSERT_EQ(level.end.rows(), n);
    ASSERT_EQ(level.finest_vertex.size(), static_cast<std::size_t>(n));
    EXPECT_TRUE(std::is_sorted(level.finest_vertex.begin(), level.finest_vertex.end()));
    if (l + 1 < hierarchy.num_levels()) {
      const double free_here = n - static_cast<double>(pair_.fixed.size());
      const double free_finer = hierarchy.level(l + 1).topology.num_vertices - static_cast<double>(pair_.fixed.size());
      EXPECT_LT(free_here, 0.7 * free_finer) << "a level must be markedly coarser than the next";
      EXPECT_GT(free_here, 0.2 * free_finer) << "a level must not skip a level's worth of vertices";
    }
    // Manifold, oriented, valid in both shells, one connectivity for both.
    EXPECT_NO_THROW(build_topology(level.topology.faces, n, "level"));
    EXPECT_NO_THROW(validate_shell({level.start, level.topology.faces}, "start"));
    EXPECT_NO_THROW(validate_shell({level.end, level.topology.faces}, "end"));
    for (int i = 0; i < n; ++i) {
      const int v = level.finest_vertex[static_cast<std::size_t>(i)];
      ASSERT_EQ(level.start.row(i), pair_.start.row(v));
      ASSERT_EQ(level.end.row(i), pair_.end.row(v));
    }
    // Fixed vertices: all present, renumbered, at their places.
    std::vector<int> fixed_finest;
    for (int v : level.fixed_vertices) fixed_finest.push_back(level.finest_vertex[static_cast<std::size_t>(v)]);
    std::sort(fixed_finest.begin(), fixed_finest.end());
    EXPECT_EQ(fixed_finest, pair_.fixed);
    // Boundaries stay boundaries, and no loop closes.
    for (int v : boundary_vertices(level.topology))
      EXPECT_TRUE(finest_boundary.count(level.finest_vertex[static_cast<std::size_t>(v)])) << "vertex " << v;
    EXPECT_EQ(boundary_loops(level.topology), loops);
    // No flipped or near-degenerate face in either shell (a face of the input
    // itself is as good as the input).
    for (const Vertices* x : {&level.start, &level.end}) {
      const Vertices& normals = finest_normals[x == &level.start ? 0 : 1];
      for (int f = 0; f < level.topology.num_faces(); ++f) {
        const auto at = [&](int i) { return level.finest_vertex[static_cast<std::size_t>(level.topology.faces(f, i))]; };
        if (finest_faces.count(face_key(at(0), at(1), at(2)))) continue;
        EXPECT_GE(smallest_angle_degrees(*x, level.topology.faces, f), options.min_angle_degrees - 1e-9) << "face " << f;
        const Eigen::Vector3d a = x->row(level.topology.faces(f, 0)), b = x->row(level.topology.faces(f, 1)),
                              c = x->row(level.topology.faces(f, 2));
        const Eigen::Vector3d normal = (b - a).cross(c - a);
        for (int i = 0; i < 3; ++i)
          EXPECT_GT(normal.dot(Eigen::Vector3d(normals.row(at(i)))), 0.0) << "face " << f << " corner " << i;
      }
    }
  }
}

TEST_P(HierarchyTest, UndoingEveryCollapseRestoresTheInputFaces) {
  const Hierarchy hierarchy = Hierarchy::build(pair_.topology, pair_.start, pair_.end, pair_.fixed, with_levels(levels()));
  ASSERT_GE(hierarchy.num_levels(), 2);
  ASSERT_FALSE(hierarchy.collapses().empty());
  const std::vector<int> finest = identity(pair_.topology.num_vertices);
  const Faces restored = hierarchy.undo_all();
  EXPECT_EQ(restored.rows(), pair_.topology.num_faces());
  EXPECT_EQ(face_set(restored, finest), face_set(pair_.topology.faces, finest));
  // Every removed vertex is gone from the coarsest level, every other is there.
  std::set<int> removed;
  for (const Collapse& collapse : hierarchy.collapses()) EXPECT_TRUE(removed.insert(collapse.removed).second);
  const Level& coarsest = hierarchy.level(0);
  EXPECT_EQ(coarsest.finest_vertex.size() + removed.size(), static_cast<std::size_t>(pair_.topology.num_vertices));
  for (int v : coarsest.finest_vertex) EXPECT_FALSE(removed.count(v));
}

/// The shells of a path restricted to level `l`'s vertices.
std::vector<Vertices> restrict_to(const Level& level, const std::vector<Vertices>& shells) {
  std::vector<Vertices> out;
  for (const Vertices& x : shells) {
    Vertices restricted(level.topology.num_vertices, 3);
    for (int i = 0; i < restricted.rows(); ++i) restricted.row(i) = x.row(level.finest_vertex[static_cast<std::size_t>(i)]);
    out.push_back(restricted);
  }
  return out;
}

/// Checks that prolongating the restriction of `path` (finest numbering) to
/// every coarse level gives the restriction to the next finer level.
void expect_prolongation_reproduces(const Hierarchy& hierarchy, const std::vector<Vertices>& path) {
  ASSERT_GE(hierarchy.num_levels(), 2);
  const Vertices& x0 = path.front();
  const double size = (x0.colwise().maxCoeff() - x0.colwise().minCoeff()).norm();
  for (int l = 0; l + 1 < hierarchy.num_levels(); ++l) {
    const std::vector<Vertices> coarse = restrict_to(hierarchy.level(l), path);
    const std::vector<Vertices> expected = restrict_to(hierarchy.level(l + 1), path);
    const std::vector<Vertices> fine = hierarchy.prolongate(l, coarse);
    ASSERT_EQ(fine.size(), expected.size());
    for (std::size_t k = 0; k < fine.size(); ++k) {
      ASSERT_EQ(fine[k].rows(), expected[k].rows());
      EXPECT_LE((fine[k] - expected[k]).cwiseAbs().maxCoeff(), 1e-12 * size) << "level " << l << " shell " << k;
    }
  }
}

TEST_P(HierarchyTest, ProlongationReproducesRigidMotionsOfTheStartShell) {
  // No fixed vertices: a rigid motion does not interpolate them linearly.
  const int steps = 4;
  const Eigen::Vector3d axis = Eigen::Vector3d(1.0, -2.0, 0.5).normalized();
  const Eigen::RowVector3d shift(0.3, 0.1, -0.7);
  std::vector<Vertices> path;
  for (int k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) / steps;
    const Eigen::Matrix3d rotation = Eigen::AngleAxisd(1.3 * t, axis).toRotationMatrix();
    path.push_back((pair_.start * rotation.transpose()).rowwise() + t * shift);
  }
  const Hierarchy hierarchy = Hierarchy::build(pair_.topology, path.front(), path.back(), {}, with_levels(levels()));
  expect_prolongation_reproduces(hierarchy, path);
}

TEST_P(HierarchyTest, ProlongationReproducesAffineImagesOfTheStartShell) {
  // Shells (1 − t) S + t (A S + b): fixed vertices follow them too.
  const int steps = 4;
  Eigen::Matrix3d map;
  map << 1.2, 0.3, -0.1, 0.05, 0.8, 0.2, -0.15, 0.1, 1.1;
  const Eigen::RowVector3d shift(0.3, 0.1, -0.7);
  const Vertices end = (pair_.start * map.transpose()).rowwise() + shift;
  std::vector<Vertices> path;
  for (int k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) / steps;
    path.push_back((1.0 - t) * pair_.start + t * end);
  }
  const Hierarchy hierarchy = Hierarchy::build(pair_.topology, pair_.start, end, pair_.fixed, with_levels(levels()));
  expect_prolongation_reproduces(hierarchy, path);
}

std::string case_name(const ::testing::TestParamInfo<std::tuple<std::size_t, int>>& info) {
  return bundled_pairs()[std::get<0>(info.param)].name + "_" + std::to_string(std::get<1>(info.param)) + "_levels";
}

INSTANTIATE_TEST_SUITE_P(BundledPairs, HierarchyTest,
                         ::testing::Combine(::testing::Values(std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{3}),
                                            ::testing::Values(2, 3, 4)),
                         case_name);

TEST(Prolongation, CarriesASolvedCoarsePathToAFinerStartThanTheLinearInterpolation) {
  const Pair pair = load(bundled_pairs()[3]);  // hemisphere, fixed rim
  const Hierarchy hierarchy = Hierarchy::build(pair.topology, pair.start, pair.end, pair.fixed, with_levels(2));
  ASSERT_EQ(hierarchy.num_levels(), 2);
  const Material material;
  const int steps = 4;
  const Level& coarse = hierarchy.level(0);
  PathEnergy coarse_energy(coarse.topology, coarse.start, coarse.end, steps, material, coarse.fixed_vertices);
  Eigen::VectorXd x = coarse_energy.linear_interpolation();
  SolverOptions options;
  options.gradient_tolerance = 1e-6;
  const SolverSummary summary = solve(coarse_energy, options, x);
  ASSERT_TRUE(summary.converged()) << summary.message;

  const std::vector<Vertices> fine_shells = hierarchy.prolongate(0, coarse_energy.shells(x));
  const Level& fine = hierarchy.level(1);
  const PathEnergy fine_energy(fine.topology, fine.start, fine.end, steps, material, fine.fixed_vertices);
  const double prolongated = fine_energy.energy(fine_energy.unknowns(fine_shells));
  const double linear = fine_energy.energy(fine_energy.linear_interpolation());
  EXPECT_TRUE(std::isfinite(prolongated));
  EXPECT_LT(prolongated, linear) << "the prolongated coarse geodesic should start closer to the fine one";
}

TEST(Prolongation, RejectsALevelWithoutFinerLevelAndShellsOfTheWrongSize) {
  const Pair pair = load(bundled_pairs()[2]);
  const Hierarchy hierarchy = Hierarchy::build(pair.topology, pair.start, pair.end, {}, with_levels(2));
  ASSERT_EQ(hierarchy.num_levels(), 2);
  const Level& coarse = hierarchy.level(0);
  EXPECT_THROW(hierarchy.prolongate(1, {pair.start, pair.end}), InputError);
  EXPECT_THROW(hierarchy.prolongate(-1, {coarse.start, coarse.end}), InputError);
  EXPECT_THROW(hierarchy.prolongate(0, {coarse.start}), InputError);
  EXPECT_THROW(hierarchy.prolongate(0, {coarse.start, pair.end}), InputError);
  EXPECT_EQ(hierarchy.prolongate(0, {coarse.start, coarse.end}).back(), pair.end);
}

void expect_input_error(const DecimationOptions& options, const std::string& mentions) {
  const Pair pair = load(bundled_pairs()[2]);
  try {
    Hierarchy::build(pair.topology, pair.start, pair.end, {}, options);
    ADD_FAILURE() << "no InputError for " << mentions;
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find(mentions), std::string::npos) << error.what();
    EXPECT_EQ(std::string(error.what()).find('\n'), std::string::npos) << error.what();
  }
}

TEST(DecimationOptions, InvalidValuesAreInputErrorsNamingTheOption) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  DecimationOptions options;
  options.levels = 0;
  expect_input_error(options, "levels must be at least 1, got 0");
  for (double reduction : {0.0, 1.0, -0.5, 1.5, nan}) {
    options = with_levels(2);
    options.reduction = reduction;
    expect_input_error(options, "reduction");
  }
  options = with_levels(2);
  options.min_angle_degrees = nan;
  expect_input_error(options, "min_angle_degrees");
  options = with_levels(2);
  options.deformation_weight = -1.0;
  expect_input_error(options, "deformation_weight");
  options = with_levels(2);
  options.deformation_weight = 1.0;
  options.material.mu = -1.0;
  expect_input_error(options, "mu");
  EXPECT_EQ(with_levels(3).validate(), "");
}

TEST(Hierarchy, RejectsFixedVerticesOutOfRangeAndShellsOfAnotherSize) {
  const Pair pair = load(bundled_pairs()[2]);
  EXPECT_THROW(Hierarchy::build(pair.topology, pair.start, pair.end, {pair.topology.num_vertices}, with_levels(2)),
               InputError);
  EXPECT_THROW(Hierarchy::build(pair.topology, pair.start, pair.end.topRows(3), {}, with_levels(2)), InputError);
}

TEST(Hierarchy, OneLevelIsTheInputItself) {
  const Pair pair = load(bundled_pairs()[0]);
  const Hierarchy hierarchy = Hierarchy::build(pair.topology, pair.start, pair.end, pair.fixed, with_levels(1));
  ASSERT_EQ(hierarchy.num_levels(), 1);
  EXPECT_TRUE(hierarchy.collapses().empty());
  EXPECT_EQ(hierarchy.level(0).topology.faces, pair.topology.faces);
  EXPECT_EQ(hierarchy.level(0).fixed_vertices, pair.fixed);
}

TEST(Hierarchy, StopsWithTheLevelsItCanReach) {
  Pair pair = load(bundled_pairs()[2]);
  pair.fixed = identity(pair.topology.num_vertices);  // nothing can be removed
  const Hierarchy rigid = Hierarchy::build(pair.topology, pair.start, pair.end, pair.fixed, with_levels(3));
  EXPECT_EQ(rigid.num_levels(), 1);
  EXPECT_TRUE(rigid.collapses().empty());
  pair.fixed.resize(pair.fixed.size() - 40);  // 40 free vertices: 12, 4, 1, then nothing to remove
  const Hierarchy few = Hierarchy::build(pair.topology, pair.start, pair.end, pair.fixed, with_levels(10));
  EXPECT_GE(few.num_levels(), 2);
  EXPECT_LT(few.num_levels(), 10);
  for (int l = 0; l + 1 < few.num_levels(); ++l)
    EXPECT_LT(few.level(l).topology.num_vertices, few.level(l + 1).topology.num_vertices);
}

/// Share of `level`'s vertices among the finest vertices of highest
/// deformation energy density (the top quarter).
double share_in_strongly_deforming_region(const Pair& pair, const Level& level, const Material& material) {
  FaceQuantities per_face;
  deformation_energy(pair.topology, material, pair.start, pair.end, &per_face);
  std::vector<double> density(static_cast<std::size_t>(pair.topology.num_vertices), 0.0), area(density.size(), 0.0);
  for (int f = 0; f < pair.topology.num_faces(); ++f) {
    const Eigen::Vector3d a = pair.start.row(pair.topology.faces(f, 0)), b = pair.start.row(pair.topology.faces(f, 1)),
                          c = pair.start.row(pair.topology.faces(f, 2));
    const double face_area = 0.5 * (b - a).cross(c - a).norm();
    for (int i = 0; i < 3; ++i) {
      density[static_cast<std::size_t>(pair.topology.faces(f, i))] += per_face.w_mem(f) + material.eta * per_face.w_bend(f);
      area[static_cast<std::size_t>(pair.topology.faces(f, i))] += face_area;
    }
  }
  for (std::size_t v = 0; v < density.size(); ++v) density[v] /= area[v];
  std::vector<double> sorted = density;
  std::sort(sorted.begin(), sorted.end());
  const double threshold = sorted[sorted.size() * 3 / 4];
  int kept = 0;
  for (int v : level.finest_vertex) kept += density[static_cast<std::size_t>(v)] >= threshold;
  return static_cast<double>(kept) / static_cast<double>(level.finest_vertex.size());
}

TEST(DeformationAwareDecimation, KeepsMoreVerticesWhereTheShellDeformsStrongly) {
  const Pair pair = load(bundled_pairs()[0]);  // the finger bends at its joint
  DecimationOptions plain = with_levels(2);
  plain.deformation_weight = 0.0;
  DecimationOptions aware = plain;
  aware.deformation_weight = 10.0;
  const Hierarchy plain_hierarchy = Hierarchy::build(pair.topology, pair.start, pair.end, pair.fixed, plain);
  const Hierarchy aware_hierarchy = Hierarchy::build(pair.topology, pair.start, pair.end, pair.fixed, aware);
  ASSERT_EQ(plain_hierarchy.num_levels(), 2);
  ASSERT_EQ(aware_hierarchy.num_levels(), 2);
  const double plain_share = share_in_strongly_deforming_region(pair, plain_hierarchy.level(0), aware.material);
  const double aware_share = share_in_strongly_deforming_region(pair, aware_hierarchy.level(0), aware.material);
  EXPECT_GT(aware_share, 1.2 * plain_share) << "plain " << plain_share << ", aware " << aware_share;
}

TEST(AutomaticLevels, KeepsTheCoarsestLevelAtAFewHundredFreeVertices) {
  Topology topology;
  const auto levels_for = [&](int vertices, int fixed, double reduction) {
    topology.num_vertices = vertices;
    return levels_for_size(topology, identity(fixed), reduction);
  };
  EXPECT_EQ(levels_for(200, 0, 0.3), 1);
  EXPECT_EQ(levels_for(kAutomaticCoarsestFreeVertices, 0, 0.3), 1);
  EXPECT_EQ(levels_for(2046, 487, 0.3), 2);   // the finger: 1559 free vertices
  EXPECT_EQ(levels_for(10242, 0, 0.3), 3);    // the sphere of Table 2: 10242, 3073, 922
  EXPECT_EQ(levels_for(10242, 0, 0.5), 6);    // 10242 ... 320
  EXPECT_EQ(levels_for(100000, 0, 0.3), 5);
  EXPECT_EQ(levels_for(2046, 2000, 0.3), 1);  // almost everything fixed
  EXPECT_THROW(levels_for(2046, 0, 1.0), InputError);
  topology.num_vertices = 10242;
  const AutomaticLevelsRule second_order = automatic_levels_rule(Backend::kNewtonCG, 0);
  EXPECT_EQ(automatic_levels(topology, {}, 2 * kAutomaticMinTurnDegrees, second_order), 3) << "a bend: by size";
  EXPECT_EQ(automatic_levels(topology, {}, 0.5 * kAutomaticMinTurnDegrees, second_order), 1) << "little turn: one level";
  const AutomaticLevelsRule lbfgs = automatic_levels_rule(Backend::kLbfgs, 0);
  EXPECT_EQ(automatic_levels(topology, {}, 0.5 * kAutomaticMinTurnDegrees, lbfgs), 3) << "unless the backend gains";
  // dfp and lbfgs with H0 = gamma I go down to 30 free vertices where the faces turn: 10242, ..., 83.
  EXPECT_EQ(automatic_levels(topology, {}, 2 * kAutomaticMinTurnDegrees, lbfgs), 5);
  EXPECT_EQ(automatic_levels(topology, {}, 2 * kAutomaticMinTurnDegrees, automatic_levels_rule(Backend::kDfp, 0)), 5);
  EXPECT_EQ(automatic_levels(topology, {}, 0.5 * kAutomaticMinTurnDegrees, automatic_levels_rule(Backend::kDfp, 0)), 1);
  EXPECT_EQ(automatic_levels(topology, {}, 2 * kAutomaticMinTurnDegrees, automatic_levels_rule(Backend::kLbfgs, 10)), 3)
      << "preconditioned: as a second-order backend";
  topology.num_vertices = 2046;  // the finger, its base fixed: 1559 free vertices
  EXPECT_EQ(automatic_levels(topology, identity(487), 60.0, automatic_levels_rule(Backend::kDfp, 0)), 4);
  EXPECT_EQ(automatic_levels(topology, identity(487), 60.0, second_order), 2);
  EXPECT_TRUE(cascade_when_mild(Backend::kLbfgs, 0));
  EXPECT_TRUE(cascade_when_mild(Backend::kNewton, 0)) << "a warm finest level saves a factorisation";
  EXPECT_EQ(automatic_levels(topology, identity(487), 0.5 * kAutomaticMinTurnDegrees,
                             automatic_levels_rule(Backend::kNewton, 0)),
            2);
  EXPECT_FALSE(cascade_when_mild(Backend::kLbfgs, 10)) << "preconditioned";
  for (const Backend backend : {Backend::kNewtonCG, Backend::kKinsol, Backend::kIpopt, Backend::kDfp})
    EXPECT_FALSE(cascade_when_mild(backend, 0)) << to_string(backend);
}

TEST(AutomaticLevels, FaceTurnSeesRotationNotScalingOrStretching) {
  const Pair finger = load(bundled_pairs()[0]), cactus = load(bundled_pairs()[1]);
  const double finger_turn = face_turn_degrees(finger.topology, finger.start, finger.end);
  const double cactus_turn = face_turn_degrees(cactus.topology, cactus.start, cactus.end);
  EXPECT_GT(finger_turn, 4 * kAutomaticMinTurnDegrees) << "the finger bends";
  EXPECT_LT(cactus_turn, 0.5 * kAutomaticMinTurnDegrees) << "the cactus arm moves, its faces barely turn";
  const Vertices& start = finger.start;
  Vertices stretched = start;
  stretched.col(0) *= 1.5;  // turns the normals of slanted faces
  Vertices scaled = 2.0 * start;
  scaled.rowwise() += Eigen::RowVector3d(1, 2, 3);
  EXPECT_NEAR(face_turn_degrees(finger.topology, start, scaled), 0.0, 1e-6);
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Vertices rotated = start * turn.transpose();
  const double angle = 0.5 * 180 / 3.14159265358979323846;
  const double rotated_turn = face_turn_degrees(finger.topology, start, rotated);
  // A face turns by the rotation's angle when its normal is across the axis, less when it leans towards it.
  EXPECT_LE(rotated_turn, angle + 1e-9);
  EXPECT_GT(rotated_turn, 0.9 * angle) << "most of the finger's faces lie along the axis";
  EXPECT_GT(face_turn_degrees(finger.topology, start, stretched), 0.0);
}

}  // namespace
}  // namespace shellnewton
