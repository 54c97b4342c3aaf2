#include "shape/marching_cubes.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/timing.h"

namespace dspslam::shape {
namespace {

using Vec3i = Eigen::Vector3i;
using Vec3d = Eigen::Vector3d;

constexpr int kBrickBits = 2;  // bricks of 4×4×4 grid points
constexpr int kBrick = 1 << kBrickBits;
constexpr int kBrickPoints = kBrick * kBrick * kBrick;
constexpr int kEdgeTypes = 7;  // edge directions: the non-zero vectors of {0, 1}³ (bits x, y, z)

constexpr std::uint8_t kEvaluated = 1;
constexpr std::uint8_t kQueued = 2;
constexpr std::uint8_t kCellTaken = 4;  // the cell whose lowest corner is this point is meshed

Vec3i CornerOffset(int c) { return Vec3i(c & 1, (c >> 1) & 1, (c >> 2) & 1); }

/// The 6 Kuhn tetrahedra of the unit cube: corners 0, e_a, e_a + e_b, 7 (bit x = 1, y = 2,
/// z = 4) for every permutation (a, b, c) of the axes. Their corners form a chain of bit
/// subsets, so every tetrahedron edge goes from a corner to a superset corner.
constexpr std::array<std::array<int, 4>, 6> kTets = {{
    {0, 1, 3, 7},  // x then y
    {0, 1, 5, 7},  // x then z
    {0, 2, 3, 7},  // y then x
    {0, 2, 6, 7},  // y then z
    {0, 4, 5, 7},  // z then x
    {0, 4, 6, 7},  // z then y
}};

/// Triangles of one Kuhn tetrahedron for one sign case, as cube-corner pairs (edges). Built
/// once from the geometry (see BuildTetTables), so orientation never depends on rounding.
struct TetCase {
  int num_edges = 0;                          ///< 0, 3 (triangle) or 4 (quad, cyclic order)
  std::array<std::array<int, 2>, 4> edges{};  ///< (lower corner, upper corner)
};
using TetTables = std::array<std::array<TetCase, 16>, 6>;

/// For every tetrahedron and inside-mask (bit k: tetrahedron corner k has sdf < 0): the edges
/// crossed, ordered so that the polygon is counter-clockwise seen from outside. The orientation
/// is decided with the crossings at edge midpoints (exact in integers); it holds for any
/// crossing positions strictly inside the edges, because the polygon's plane then always
/// separates the inside corners from the outside ones, so it never degenerates.
TetTables BuildTetTables() {
  TetTables tables{};
  for (int t = 0; t < 6; ++t) {
    const auto& tet = kTets[t];
    for (int mask = 1; mask < 15; ++mask) {
      std::vector<int> in, out;
      for (int k = 0; k < 4; ++k) ((mask >> k) & 1 ? in : out).push_back(tet[k]);
      std::vector<std::array<int, 2>> edges;
      if (in.size() == 1 || out.size() == 1) {
        const int lone = in.size() == 1 ? in[0] : out[0];
        const std::vector<int>& others = in.size() == 1 ? out : in;
        for (const int o : others) edges.push_back({lone, o});
      } else {
        edges = {{in[0], out[0]}, {in[0], out[1]}, {in[1], out[1]}, {in[1], out[0]}};
      }
      auto midpoint = [](const std::array<int, 2>& e) {
        return ((CornerOffset(e[0]) + CornerOffset(e[1])).cast<double>() * 0.5).eval();
      };
      const Vec3d p0 = midpoint(edges[0]), p1 = midpoint(edges[1]), p2 = midpoint(edges[2]);
      const Vec3d q = CornerOffset(in[0]).cast<double>();
      if ((p1 - p0).cross(p2 - p0).dot(q - p0) > 0.0) std::reverse(edges.begin() + 1, edges.end());
      TetCase& c = tables[t][mask];
      c.num_edges = static_cast<int>(edges.size());
      for (std::size_t k = 0; k < edges.size(); ++k) {
        // Kuhn edges join a corner to a superset corner: that subset corner is the lower end.
        const int a = edges[k][0], b = edges[k][1];
        c.edges[k] = (a & b) == a ? std::array<int, 2>{a, b} : std::array<int, 2>{b, a};
      }
    }
  }
  return tables;
}

class GridMesher {
 public:
  GridMesher(const BatchSdf& sdf, const Vec3d& origin, const Vec3d& h, const Vec3i& n,
             const MarchingCubesOptions& options, MarchingCubesStats* stats)
      : sdf_(sdf), origin_(origin), h_(h), n_(n), options_(options), stats_(stats) {
    nb_ = (n_.array() + kBrick) / kBrick;  // bricks cover points 0..n inclusive
    brick_of_.assign(static_cast<std::size_t>(nb_.x()) * nb_.y() * nb_.z(), -1);
  }

  Mesh Run(int coarse) {
    stats_->coarse_cell_size = coarse;
    // Level 0: every coarse cell.
    std::vector<Vec3i> cells;
    for (int k = 0; k < n_.z(); k += coarse) {
      for (int j = 0; j < n_.y(); j += coarse) {
        for (int i = 0; i < n_.x(); i += coarse) cells.emplace_back(i, j, k);
      }
    }
    for (const Vec3i& c : cells) RequestCorners(c, coarse);
    Flush();
    std::vector<Vec3i> fine;  // fine cells with a sign change
    int s = coarse;
    while (true) {
      std::vector<Vec3i> active;
      const float threshold = static_cast<float>(options_.refine_margin * s * h_.norm());
      for (const Vec3i& c : cells) {
        const CellState state = Classify(c, s);
        if (s == 1) {
          if (state.sign_change) fine.push_back(c);
        } else if (state.sign_change || state.max_abs <= threshold) {
          active.push_back(c);
        }
      }
      if (s == 1) break;
      const int half = s / 2;
      cells.clear();
      for (const Vec3i& c : active) {
        for (int child = 0; child < 8; ++child) {
          const Vec3i cc = c + half * CornerOffset(child);
          if ((cc.array() >= n_.array()).any()) continue;
          cells.push_back(cc);
          RequestCorners(cc, half);
        }
      }
      Flush();
      s = half;
    }

    // Mesh the sign-changing fine cells; flood across sign-changing faces into cells that the
    // coarse pass missed (only possible when the SDF overestimates distances).
    vertices_.reserve(2 * fine.size());
    triangles_.reserve(4 * fine.size());
    for (const Vec3i& c : fine) flags_[Slot(c)] |= kCellTaken;
    std::vector<Vec3i> work = std::move(fine);
    bool first_round = true;
    while (!work.empty()) {
      std::vector<Vec3i> next;
      for (const Vec3i& c : work) {
        std::size_t slots[8];
        float v[8];
        for (int k = 0; k < 8; ++k) {
          slots[k] = Slot(c + CornerOffset(k));
          v[k] = values_[slots[k]];
        }
        Polygonise(c, slots, v);
        if (options_.flood_fill) FloodNeighbours(c, v, &next);
      }
      stats_->cells_polygonised += static_cast<std::int64_t>(work.size());
      if (!first_round) stats_->flood_cells += static_cast<std::int64_t>(work.size());
      Flush();
      work = std::move(next);
      first_round = false;
    }

    Mesh mesh;
    mesh.vertices = std::move(vertices_);
    mesh.triangles = std::move(triangles_);
    return mesh;
  }

 private:
  struct CellState {
    bool sign_change = false;
    float max_abs = 0.0f;
  };

  std::size_t BrickIndex(const Vec3i& p) const {
    return static_cast<std::size_t>(p.x() >> kBrickBits) +
           static_cast<std::size_t>(nb_.x()) *
               (static_cast<std::size_t>(p.y() >> kBrickBits) +
                static_cast<std::size_t>(nb_.y()) * static_cast<std::size_t>(p.z() >> kBrickBits));
  }
  static int Local(const Vec3i& p) {
    return (p.x() & (kBrick - 1)) +
           kBrick * ((p.y() & (kBrick - 1)) + kBrick * (p.z() & (kBrick - 1)));
  }
  /// Storage slot of grid point p, allocating its brick when needed.
  std::size_t Slot(const Vec3i& p) {
    int& b = brick_of_[BrickIndex(p)];
    if (b < 0) {
      b = static_cast<int>(values_.size() / kBrickPoints);
      values_.resize(values_.size() + kBrickPoints, 0.0f);
      flags_.resize(flags_.size() + kBrickPoints, 0);
      vref_.resize(vref_.size() + kBrickPoints, -1);
    }
    return static_cast<std::size_t>(b) * kBrickPoints + static_cast<std::size_t>(Local(p));
  }

  Vec3i Clamp(const Vec3i& p) const { return p.cwiseMin(n_); }

  void Request(const Vec3i& p) {
    const std::size_t slot = Slot(p);
    if (flags_[slot] & (kEvaluated | kQueued)) return;
    flags_[slot] |= kQueued;
    pending_.push_back({p, slot});
  }
  void RequestCorners(const Vec3i& c, int s) {
    for (int k = 0; k < 8; ++k) Request(Clamp(c + s * CornerOffset(k)));
  }

  void Flush() {
    const std::size_t batch = static_cast<std::size_t>(options_.batch_size);
    Eigen::Matrix3Xf points;
    Eigen::VectorXf values;
    for (std::size_t start = 0; start < pending_.size(); start += batch) {
      const std::size_t count = std::min(batch, pending_.size() - start);
      points.resize(3, static_cast<Eigen::Index>(count));
      for (std::size_t i = 0; i < count; ++i) {
        const Vec3d x = origin_ + h_.cwiseProduct(pending_[start + i].point.cast<double>());
        points.col(static_cast<Eigen::Index>(i)) = x.cast<float>();
      }
      sdf_(points, &values);
      if (values.size() != static_cast<Eigen::Index>(count)) {
        throw std::logic_error("MarchingCubes: the SDF returned " + std::to_string(values.size()) +
                               " values for " + std::to_string(count) + " points");
      }
      ++stats_->sdf_calls;
      stats_->sdf_evaluations += static_cast<std::int64_t>(count);
      for (std::size_t i = 0; i < count; ++i) {
        const Vec3i& p = pending_[start + i].point;
        float v = values(static_cast<Eigen::Index>(i));
        if (std::isnan(v)) v = std::numeric_limits<float>::max();  // unknown counts as outside
        if (options_.close_at_boundary && v < 0.0f &&
            ((p.array() == 0).any() || (p.array() == n_.array()).any())) {
          v = kBoundaryValue;
        }
        const std::size_t slot = pending_[start + i].slot;
        values_[slot] = v;
        flags_[slot] = static_cast<std::uint8_t>((flags_[slot] & ~kQueued) | kEvaluated);
      }
    }
    pending_.clear();
  }

  CellState Classify(const Vec3i& c, int s) {
    CellState state;
    bool any_in = false, any_out = false;
    for (int k = 0; k < 8; ++k) {
      const float v = values_[Slot(Clamp(c + s * CornerOffset(k)))];
      (v < 0.0f ? any_in : any_out) = true;
      state.max_abs = std::max(state.max_abs, std::abs(v));
    }
    state.sign_change = any_in && any_out;
    return state;
  }

  /// Queues the face neighbours of fine cell c across faces whose corners change sign.
  void FloodNeighbours(const Vec3i& c, const float* v, std::vector<Vec3i>* next) {
    for (int axis = 0; axis < 3; ++axis) {
      for (int side = 0; side < 2; ++side) {
        bool in = false, out = false;
        for (int k = 0; k < 8; ++k) {
          if (((k >> axis) & 1) != side) continue;
          (v[k] < 0.0f ? in : out) = true;
        }
        if (!(in && out)) continue;
        Vec3i nc = c;
        nc[axis] += side ? 1 : -1;
        if (nc[axis] < 0 || nc[axis] >= n_[axis]) continue;
        const std::size_t slot = Slot(nc);
        if (flags_[slot] & kCellTaken) continue;
        flags_[slot] |= kCellTaken;
        RequestCorners(nc, 1);
        next->push_back(nc);
      }
    }
  }

  /// Id of the vertex on the edge from cube corner lo to corner hi of cell c.
  int EdgeVertex(const Vec3i& c, const std::size_t* slots, const float* v, int lo, int hi) {
    int& ref = vref_[slots[lo]];
    if (ref < 0) {
      ref = static_cast<int>(vids_.size());
      vids_.insert(vids_.end(), kEdgeTypes, -1);
    }
    int& id = vids_[static_cast<std::size_t>(ref) + static_cast<std::size_t>((hi ^ lo) - 1)];
    if (id < 0) {
      double t =
          static_cast<double>(v[lo]) / (static_cast<double>(v[lo]) - static_cast<double>(v[hi]));
      t = std::clamp(t, static_cast<double>(options_.edge_clamp),
                     1.0 - static_cast<double>(options_.edge_clamp));
      const Vec3d grid_point =
          (c + CornerOffset(lo)).cast<double>() + t * CornerOffset(hi ^ lo).cast<double>();
      id = static_cast<int>(vertices_.size());
      vertices_.push_back((origin_ + h_.cwiseProduct(grid_point)).cast<float>());
    }
    return id;
  }

  void Polygonise(const Vec3i& c, const std::size_t* slots, const float* v) {
    static const TetTables tables = BuildTetTables();
    for (int t = 0; t < 6; ++t) {
      const auto& tet = kTets[t];
      int mask = 0;
      for (int k = 0; k < 4; ++k) mask |= (v[tet[k]] < 0.0f ? 1 : 0) << k;
      const TetCase& tc = tables[t][mask];
      if (tc.num_edges == 0) continue;
      int id[4];
      for (int k = 0; k < tc.num_edges; ++k) {
        id[k] = EdgeVertex(c, slots, v, tc.edges[k][0], tc.edges[k][1]);
      }
      if (tc.num_edges == 3) {
        triangles_.emplace_back(id[0], id[1], id[2]);
        continue;
      }
      // Quad: split along the shorter diagonal.
      const float d02 = (vertices_[id[0]] - vertices_[id[2]]).squaredNorm();
      const float d13 = (vertices_[id[1]] - vertices_[id[3]]).squaredNorm();
      if (d02 <= d13) {
        triangles_.emplace_back(id[0], id[1], id[2]);
        triangles_.emplace_back(id[0], id[2], id[3]);
      } else {
        triangles_.emplace_back(id[0], id[1], id[3]);
        triangles_.emplace_back(id[1], id[2], id[3]);
      }
    }
  }

  struct Pending {
    Vec3i point;
    std::size_t slot;
  };

  static constexpr float kBoundaryValue = 1e-7f;

  const BatchSdf& sdf_;
  Vec3d origin_, h_;
  Vec3i n_, nb_;
  const MarchingCubesOptions& options_;
  MarchingCubesStats* stats_;
  std::vector<int> brick_of_;        ///< brick grid -> brick number, -1 when not allocated
  std::vector<float> values_;        ///< per point slot
  std::vector<std::uint8_t> flags_;  ///< per point slot
  std::vector<int> vref_;            ///< per point slot: offset of its 7 edge vertex ids, or -1
  std::vector<int> vids_;            ///< 7 vertex ids per point with a crossing edge
  std::vector<Pending> pending_;
  std::vector<Eigen::Vector3f> vertices_;
  std::vector<Eigen::Vector3i> triangles_;
};

}  // namespace

void MarchingCubesOptions::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("MarchingCubesOptions: " + what);
  };
  if (resolution < 1 || resolution > 4096) fail("resolution must be in [1, 4096]");
  if (coarse_cell_size < 0 || (coarse_cell_size & (coarse_cell_size - 1)) != 0) {
    fail("coarse_cell_size must be 0 (auto) or a power of two");
  }
  if (!(refine_margin > 0.0)) fail("refine_margin must be > 0");
  if (!(edge_clamp > 0.0f && edge_clamp < 0.25f)) fail("edge_clamp must be in (0, 0.25)");
  if (batch_size < 1) fail("batch_size must be >= 1");
}

Mesh MarchingCubes(const BatchSdf& sdf, const Eigen::AlignedBox3d& box,
                   const MarchingCubesOptions& options, MarchingCubesStats* stats) {
  options.Check();
  if (box.isEmpty() || !(box.sizes().array() > 0.0).all() || !box.sizes().allFinite()) {
    throw std::invalid_argument("MarchingCubes: the box must have positive finite extents");
  }
  const core::Timer timer;
  MarchingCubesStats local_stats;
  MarchingCubesStats* st = stats != nullptr ? stats : &local_stats;
  *st = MarchingCubesStats{};

  Vec3d lo = box.min(), extent = box.sizes();
  Vec3i n;
  Vec3d h;
  if (options.isotropic) {
    const double cell = extent.maxCoeff() / options.resolution;
    for (int k = 0; k < 3; ++k) {
      n[k] = std::max(1, static_cast<int>(std::ceil(extent[k] / cell - 1e-9)));
      h[k] = cell;
    }
    const Vec3d grown = n.cast<double>() * cell;
    lo -= 0.5 * (grown - extent);
  } else {
    n = Vec3i::Constant(options.resolution);
    h = extent / options.resolution;
  }
  st->cells = n;
  st->cell_size = h;
  st->dense_grid_points = static_cast<std::int64_t>(n.x() + 1) * (n.y() + 1) * (n.z() + 1);

  int coarse = 1;
  if (options.coarse_to_fine) {
    if (options.coarse_cell_size > 0) {
      coarse = options.coarse_cell_size;
    } else {
      while (coarse * 2 * 8 <= n.maxCoeff()) coarse *= 2;
    }
  }
  GridMesher mesher(sdf, lo, h, n, options, st);
  Mesh mesh = mesher.Run(coarse);
  if (options.compute_normals) ComputeVertexNormals(&mesh);
  st->time_ms = timer.ElapsedMs();
  return mesh;
}

}  // namespace dspslam::shape
