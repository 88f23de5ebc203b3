#pragma once
/// @file
/// The multilevel cascade of the paper (§8): one sequence of edge collapses
/// decimates both end shells at once, so every level is a pair of shells with
/// the same connectivity; a coarse path is carried to the next finer level by
/// nodal interpolation of the re-inserted vertices (prolongation).

#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

namespace shellnewton {

/// How the hierarchy is built.
struct DecimationOptions {
  int levels = 1;            ///< levels, the finest (the input) included; 1: no decimation
  double reduction = 0.3;    ///< node factor between consecutive levels, 0 < F < 1
  double min_angle_degrees = 5.0;  ///< no collapse may leave a triangle with a smaller angle, in either shell
  /// Weight of the local deformation energy density in the collapse cost
  /// (0: plain quadrics of both shapes): strongly deforming regions stay fine.
  /// The default is the measured choice of docs/multilevel.md.
  double deformation_weight = 10.0;
  /// The material whose energy density deformation_weight weighs.
  Material material;

  /// Empty when valid, else the first invalid option in one line.
  std::string validate() const;
};

/// One level: a pair of shells with the same connectivity, whose vertices are
/// a subset of the finest level's (halfedge collapses keep positions).
struct Level {
  Topology topology;                  ///< connectivity, vertices numbered 0..n_l−1
  Vertices start, end;                ///< the end shells at this resolution
  std::vector<int> finest_vertex;     ///< finest-level index of each vertex, ascending
  std::vector<int> fixed_vertices;    ///< fixed vertices in this level's numbering
};

/// One halfedge collapse: `removed` (a finest-level vertex index) merges into
/// `kept`. The faces are what is needed to undo it.
struct Collapse {
  int removed = -1;
  int kept = -1;
  /// The faces (finest-level indices) incident to `removed` before the collapse.
  Faces faces_before;
};

/// The levels of the cascade, coarsest first; level(num_levels()−1) is the input.
class Hierarchy {
 public:
  /// Decimates start and end together. `fixed` vertices are never removed,
  /// boundary vertices are only collapsed along the boundary. Throws
  /// InputError for invalid options.
  static Hierarchy build(const Topology& topology, const Vertices& start, const Vertices& end,
                         const std::vector<int>& fixed, const DecimationOptions& options);

  int num_levels() const { return static_cast<int>(levels_.size()); }
  const Level& level(int l) const { return levels_.at(static_cast<std::size_t>(l)); }
  /// Every collapse, in the order applied (finest to coarsest).
  const std::vector<Collapse>& collapses() const { return collapses_; }

  /// The faces (finest-level numbering) after undoing every collapse from the
  /// coarsest level: the input's faces, up to the order of the list.
  Faces undo_all() const;

  /// Carries the shells of a path on level l (K+1 shells, end shells
  /// included) to level l+1: coarse vertices keep their positions, re-inserted
  /// ones follow the local deformation of their neighbourhood from the
  /// reference shell that maps it best (the level's start shell, the linear
  /// interpolation at k/K, or its end shell; exact for affine images of the
  /// start shell), fixed vertices take their prescribed positions, and the
  /// end shells are level l+1's own.
  std::vector<Vertices> prolongate(int l, const std::vector<Vertices>& coarse_shells) const;

 private:
  std::vector<Level> levels_;
  std::vector<Collapse> collapses_;
  std::vector<int> level_collapse_end_;  ///< collapses_[0 .. end_l) take the finest level to level l
};

/// Writes every level of `hierarchy` into `directory` (created if missing),
/// coarsest first: level_<l>_start.ply, level_<l>_end.ply and
/// level_<l>_fixed.txt (the level's fixed vertices, one a line, readable by
/// read_vertex_indices), l = 0 .. num_levels()−1; such files of levels
/// beyond these (an earlier, deeper hierarchy) are removed. Throws InputError
/// when a file cannot be written.
void write_levels(const Hierarchy& hierarchy, const std::string& directory);

/// How far the deformation from `start` to `end` turns the surface: the 90th
/// percentile over the faces of the angle (degrees) between a face's normals
/// in the two shells. Translations and uniform scaling turn nothing, a rigid
/// rotation turns every face by its angle.
double face_turn_degrees(const Topology& topology, const Vertices& start, const Vertices& end);

inline constexpr double kAutomaticMinTurnDegrees = 10.0;
inline constexpr int kAutomaticCoarsestFreeVertices = 300;
inline constexpr int kAutomaticCoarsestFreeVerticesGradientOnly = 30;

/// The levels that the mesh size allows (`decimate --levels auto`): as many
/// as keep the coarsest level at no fewer than `coarsest_free_vertices` free
/// (not fixed) vertices, with `reduction` between levels, i.e.
/// L = 1 + floor(log(free / coarsest_free_vertices) / log(1 / reduction)), at least 1.
/// Below a few hundred vertices a level no longer resolves the shape, and its
/// solve costs next to nothing, so coarser levels would not pay.
int levels_for_size(const Topology& topology, const std::vector<int>& fixed, double reduction = 0.3,
                    int coarsest_free_vertices = kAutomaticCoarsestFreeVertices);

/// How deep `solve --levels auto` cascades for the finest level's backend
/// (automatic_levels_rule).
struct AutomaticLevelsRule {
  bool cascade_when_mild = false;  ///< cascade_when_mild: coarse levels even where the faces turn little
  int coarsest_free_vertices = kAutomaticCoarsestFreeVertices;  ///< the size rule's coarsest level where they turn
};
/// Second-order backends and preconditioned quasi-Newton ones: the coarsest
/// level keeps kAutomaticCoarsestFreeVertices free vertices. dfp and lbfgs
/// with H₀ = γI: kAutomaticCoarsestFreeVerticesGradientOnly, since
/// their coarse levels cost next to nothing and cut the finest level's
/// iterations the more the coarser they go (the finger: dfp 792 finest
/// iterations and 50 s with 4 levels, 24 365 and 207 s with 2;
/// docs/multilevel.md, "--levels auto").
AutomaticLevelsRule automatic_levels_rule(Backend backend, int precondition_every);

/// The number of levels `solve --levels auto` uses: levels_for_size down to
/// the rule's coarsest level, or one when the faces turn by less than
/// kAutomaticMinTurnDegrees (`turn_degrees`, face_turn_degrees) unless the
/// rule cascades when mild (then by size down to 300 free vertices). From
/// the linear interpolation of such shells, already close to the geodesic
/// (there is no rotation for it to shorten), most backends need fewer
/// iterations on the finest mesh than coarse levels cost (docs/multilevel.md,
/// "--levels auto").
int automatic_levels(const Topology& topology, const std::vector<int>& fixed, double turn_degrees,
                     const AutomaticLevelsRule& rule, double reduction = 0.3);
/// Whether coarse levels pay for the finest level's `backend` even from such
/// a close start: for lbfgs with H₀ = γI, which needs hundreds of
/// iterations from any start and fewer after coarse levels, and for newton,
/// whose finest level then starts warm and factorises the path Hessian once
/// where the cold start's projected and exact phases factorise it twice.
/// Not for the other second-order backends (a few iterations either way),
/// nor dfp, whose coarse levels take thousands of iterations from a close
/// start, nor a preconditioned lbfgs (`precondition_every` > 0).
bool cascade_when_mild(Backend backend, int precondition_every);

}  // namespace shellnewton
