#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "sim/random.h"

namespace dspslam::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3f;

constexpr float kPi = std::numbers::pi_v<float>;

class MeshBuilder {
 public:
  MeshBuilder(StaticMesh* mesh, std::vector<Surface>* surfaces)
      : mesh_(mesh), surfaces_(surfaces) {}

  uint32_t AddSurface(const Surface& s) {
    surfaces_->push_back(s);
    return static_cast<uint32_t>(surfaces_->size() - 1);
  }

  uint32_t Vertex(const Vector3f& p, const Vector3f& n) {
    mesh_->vertices.push_back(p);
    mesh_->normals.push_back(n);
    return static_cast<uint32_t>(mesh_->vertices.size() - 1);
  }

  void Triangle(uint32_t a, uint32_t b, uint32_t c, uint32_t surface) {
    mesh_->triangles.push_back({a, b, c});
    mesh_->surface.push_back(surface);
  }

  /// Quad a b c d (counter-clockwise seen from outside) with a flat normal.
  void Quad(const Vector3f& a, const Vector3f& b, const Vector3f& c, const Vector3f& d,
            uint32_t surface) {
    const Vector3f n = (b - a).cross(d - a).normalized();
    const uint32_t ia = Vertex(a, n), ib = Vertex(b, n), ic = Vertex(c, n), id = Vertex(d, n);
    Triangle(ia, ib, ic, surface);
    Triangle(ia, ic, id, surface);
  }

  /// Vertical wall from (x0, y0) to (x1, y1), z in [z0, z1], facing to the right of the
  /// direction 0→1 (seen from above).
  void Wall(const Vector2d& p0, const Vector2d& p1, double z0, double z1, uint32_t surface) {
    const Vector3f a(static_cast<float>(p0.x()), static_cast<float>(p0.y()),
                     static_cast<float>(z0));
    const Vector3f b(static_cast<float>(p1.x()), static_cast<float>(p1.y()),
                     static_cast<float>(z0));
    const Vector3f c(static_cast<float>(p1.x()), static_cast<float>(p1.y()),
                     static_cast<float>(z1));
    const Vector3f d(static_cast<float>(p0.x()), static_cast<float>(p0.y()),
                     static_cast<float>(z1));
    // (b − a) × (d − a) points to the right of a→b: the outside.
    Quad(a, b, c, d, surface);
  }

  /// Oriented box: centre, half extents along its axes (columns of R).
  void Box(const Vector3f& c, const Vector3f& h, const Eigen::Matrix3f& R,
           const std::array<uint32_t, 6>& face_surface, bool bottom = false) {
    Vector3f corner[8];
    for (int k = 0; k < 8; ++k) {
      const Vector3f s((k & 1) ? 1.f : -1.f, (k & 2) ? 1.f : -1.f, (k & 4) ? 1.f : -1.f);
      corner[k] = c + R * s.cwiseProduct(h);
    }
    // Faces: +x, -x, +y, -y, +z, -z (counter-clockwise seen from outside).
    Quad(corner[1], corner[3], corner[7], corner[5], face_surface[0]);
    Quad(corner[2], corner[0], corner[4], corner[6], face_surface[1]);
    Quad(corner[3], corner[2], corner[6], corner[7], face_surface[2]);
    Quad(corner[0], corner[1], corner[5], corner[4], face_surface[3]);
    Quad(corner[4], corner[5], corner[7], corner[6], face_surface[4]);
    if (bottom) Quad(corner[0], corner[2], corner[3], corner[1], face_surface[5]);
  }

  /// Vertical cylinder with smooth normals and a cap on top.
  void Cylinder(const Vector3f& base, float radius, float height, int segments, uint32_t side,
                uint32_t cap) {
    const uint32_t first = static_cast<uint32_t>(mesh_->vertices.size());
    for (int k = 0; k <= segments; ++k) {
      const float a = 2.f * kPi * static_cast<float>(k) / static_cast<float>(segments);
      const Vector3f n(std::cos(a), std::sin(a), 0.f);
      Vertex(base + radius * n, n);
      Vertex(base + radius * n + Vector3f(0.f, 0.f, height), n);
    }
    for (int k = 0; k < segments; ++k) {
      const uint32_t a = first + 2 * k, b = a + 2;
      Triangle(a, b, b + 1, side);
      Triangle(a, b + 1, a + 1, side);
    }
    const Vector3f up(0.f, 0.f, 1.f);
    const uint32_t centre = Vertex(base + Vector3f(0.f, 0.f, height), up);
    uint32_t prev = 0;
    for (int k = 0; k <= segments; ++k) {
      const float a = 2.f * kPi * static_cast<float>(k) / static_cast<float>(segments);
      const uint32_t v =
          Vertex(base + Vector3f(radius * std::cos(a), radius * std::sin(a), height), up);
      if (k > 0) Triangle(centre, prev, v, cap);
      prev = v;
    }
  }

  /// Icosphere (subdivided `levels` times) with radial noise displacement: tree crowns.
  void Blob(const Vector3f& centre, const Vector3f& radii, int levels, float bumpiness,
            uint32_t seed, uint32_t surface) {
    std::vector<Vector3f> v;
    std::vector<std::array<uint32_t, 3>> f;
    const float t = (1.f + std::sqrt(5.f)) / 2.f;
    const float base[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                               {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                               {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    for (const auto& b : base) v.push_back(Vector3f(b[0], b[1], b[2]).normalized());
    f = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
         {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
         {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
    for (int l = 0; l < levels; ++l) {
      std::vector<std::array<uint32_t, 3>> nf;
      std::vector<std::pair<uint64_t, uint32_t>> cache;
      auto mid = [&](uint32_t a, uint32_t b) {
        const uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
        for (const auto& [k, i] : cache)
          if (k == key) return i;
        v.push_back((v[a] + v[b]).normalized());
        const uint32_t i = static_cast<uint32_t>(v.size() - 1);
        cache.emplace_back(key, i);
        return i;
      };
      for (const auto& tri : f) {
        const uint32_t a = mid(tri[0], tri[1]), b = mid(tri[1], tri[2]), c = mid(tri[2], tri[0]);
        nf.push_back({tri[0], a, c});
        nf.push_back({tri[1], b, a});
        nf.push_back({tri[2], c, b});
        nf.push_back({a, b, c});
      }
      f = std::move(nf);
    }
    // Displace radially; normals from the displaced faces.
    std::vector<Vector3f> p(v.size());
    for (size_t k = 0; k < v.size(); ++k) {
      const float n = ValueNoise(v[k].x() * 1.7f, v[k].y() * 1.7f, v[k].z() * 1.7f, seed) - 0.5f;
      const float n2 =
          ValueNoise(v[k].x() * 4.1f, v[k].y() * 4.1f, v[k].z() * 4.1f, seed + 1) - 0.5f;
      const float r = 1.f + bumpiness * (1.2f * n + 0.5f * n2);
      p[k] = centre + (v[k] * r).cwiseProduct(radii);
    }
    std::vector<Vector3f> normals(v.size(), Vector3f::Zero());
    for (const auto& tri : f) {
      const Vector3f n = (p[tri[1]] - p[tri[0]]).cross(p[tri[2]] - p[tri[0]]);
      for (uint32_t i : tri) normals[i] += n;
    }
    const uint32_t first = static_cast<uint32_t>(mesh_->vertices.size());
    for (size_t k = 0; k < v.size(); ++k) Vertex(p[k], normals[k].normalized());
    for (const auto& tri : f) Triangle(first + tri[0], first + tri[1], first + tri[2], surface);
  }

 private:
  StaticMesh* mesh_;
  std::vector<Surface>* surfaces_;
};

Surface Planar(SurfaceKind kind, uint32_t seed, const Vector3f& origin, const Vector3f& u,
               const Vector3f& v) {
  Surface s;
  s.kind = kind;
  s.seed = seed;
  s.origin = origin;
  s.u_axis = u;
  s.v_axis = v;
  return s;
}

/// Street positions: cumulative random block lengths, centred on 0.
std::vector<double> StreetPositions(int n, double lo, double hi, Rng& rng) {
  std::vector<double> x(n, 0.0);
  for (int i = 1; i < n; ++i) x[i] = x[i - 1] + rng.Uniform(lo, hi);
  const double mid = 0.5 * (x.front() + x.back());
  for (double& v : x) v -= mid;
  return x;
}

inline float Clampf(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }

}  // namespace

World::World(const CityOptions& options, uint64_t seed) : options_(options) {
  CheckCityOptions(options_);
  Build(seed);
  mesh_.shading.resize(mesh_.triangles.size());
  for (size_t k = 0; k < mesh_.triangles.size(); ++k) {
    const auto& t = mesh_.triangles[k];
    mesh_.shading[k] = {mesh_.normals[t[0]], mesh_.normals[t[1]], mesh_.normals[t[2]],
                        mesh_.surface[k]};
  }
}

void World::Build(uint64_t seed) {
  const CityOptions& o = options_;
  Rng rng = Rng::Stream(seed, 0x0c17);
  street_x_ = StreetPositions(o.streets_x, o.block_min, o.block_max, rng);
  street_y_ = StreetPositions(o.streets_y, o.block_min, o.block_max, rng);
  for (int i = 0; i < o.streets_x; ++i)
    dash_phase_x_.push_back(static_cast<float>(rng.Uniform(0, 9)));
  for (int j = 0; j < o.streets_y; ++j)
    dash_phase_y_.push_back(static_cast<float>(rng.Uniform(0, 9)));
  sky_seed_ = static_cast<uint32_t>(rng.Bits());
  ground_seed_ = static_cast<uint32_t>(rng.Bits());
  {
    const double az = rng.Uniform(0.0, 2.0 * std::numbers::pi);
    const double el = rng.Uniform(0.55, 0.95);  // 31°..54°
    sun_ =
        Vector3f(static_cast<float>(std::cos(el) * std::cos(az)),
                 static_cast<float>(std::cos(el) * std::sin(az)), static_cast<float>(std::sin(el)));
  }

  const double rhw = o.road_half_width, sw = o.sidewalk_width, kh = o.kerb_height;
  const double x_lo = street_x_.front() - rhw - o.outer_margin;
  const double x_hi = street_x_.back() + rhw + o.outer_margin;
  const double y_lo = street_y_.front() - rhw - o.outer_margin;
  const double y_hi = street_y_.back() + rhw + o.outer_margin;
  bounds_ = Eigen::Vector4d(x_lo, y_lo, x_hi, y_hi);

  MeshBuilder mb(&mesh_, &surfaces_);
  const Vector3f X = Vector3f::UnitX(), Y = Vector3f::UnitY(), Z = Vector3f::UnitZ();

  // Ground: one large quad of asphalt.
  {
    const float m = 400.f;
    const uint32_t s =
        mb.AddSurface(Planar(SurfaceKind::kGround, ground_seed_, Vector3f::Zero(), X, Y));
    mb.Quad(Vector3f(static_cast<float>(x_lo) - m, static_cast<float>(y_lo) - m, 0.f),
            Vector3f(static_cast<float>(x_hi) + m, static_cast<float>(y_lo) - m, 0.f),
            Vector3f(static_cast<float>(x_hi) + m, static_cast<float>(y_hi) + m, 0.f),
            Vector3f(static_cast<float>(x_lo) - m, static_cast<float>(y_hi) + m, 0.f), s);
  }

  // Block edges: the kerb lines between the streets (and the city boundary outside).
  std::vector<double> bx = {x_lo}, by = {y_lo};
  for (double x : street_x_) {
    bx.push_back(x - rhw);
    bx.push_back(x + rhw);
  }
  bx.push_back(x_hi);
  for (double y : street_y_) {
    by.push_back(y - rhw);
    by.push_back(y + rhw);
  }
  by.push_back(y_hi);

  auto add_building = [&](const Vector2d& lo, const Vector2d& hi, double height, int style,
                          uint32_t roof_seed) {
    // Four facades (each with its own uv frame: u from the left end seen from outside) and a roof.
    const double z1 = height;
    const Vector2d c[4] = {{lo.x(), lo.y()}, {hi.x(), lo.y()}, {hi.x(), hi.y()}, {lo.x(), hi.y()}};
    for (int k = 0; k < 4; ++k) {
      // Walking c[k] → c[k+1] counter-clockwise around the footprint puts the outside on the right.
      const Vector2d a = c[k], b = c[(k + 1) % 4];
      const Vector2d dir = (b - a).normalized();
      Surface s;
      s.kind = SurfaceKind::kFacade;
      s.style = style;
      s.seed = styles_[style].seed;
      s.origin = Vector3f(static_cast<float>(a.x()), static_cast<float>(a.y()), 0.f);
      s.u_axis = Vector3f(static_cast<float>(dir.x()), static_cast<float>(dir.y()), 0.f);
      s.v_axis = Z;
      s.width = static_cast<float>((b - a).norm());
      // Walking a→b with the outside on the right: seen from outside, a is the left end.
      const uint32_t id = mb.AddSurface(s);
      mb.Wall(a, b, 0.0, z1, id);
    }
    const uint32_t roof =
        mb.AddSurface(Planar(SurfaceKind::kRoof, roof_seed, Vector3f::Zero(), X, Y));
    const float zf = static_cast<float>(z1);
    mb.Quad(Vector3f(static_cast<float>(lo.x()), static_cast<float>(lo.y()), zf),
            Vector3f(static_cast<float>(hi.x()), static_cast<float>(lo.y()), zf),
            Vector3f(static_cast<float>(hi.x()), static_cast<float>(hi.y()), zf),
            Vector3f(static_cast<float>(lo.x()), static_cast<float>(hi.y()), zf), roof);
  };

  auto new_style = [&]() {
    styles_.push_back(MakeFacadeStyle(rng.Bits()));
    return static_cast<int>(styles_.size() - 1);
  };

  // Awning over a shop: a thin sloping box in front of a facade.
  auto add_awning = [&](const Vector2d& a, const Vector2d& b, const Vector2d& out, double z) {
    const Vector2d mid = 0.5 * (a + b);
    const double len = (b - a).norm();
    const double depth = 1.3;
    const Vector2d along = (b - a) / len;
    Eigen::Matrix3f R;
    const float slope = 0.25f;
    const Vector3f ax(static_cast<float>(along.x()), static_cast<float>(along.y()), 0.f);
    Vector3f ay(static_cast<float>(out.x()), static_cast<float>(out.y()), -slope);
    ay.normalize();
    const Vector3f az = ax.cross(ay).normalized();
    R.col(0) = ax;
    R.col(1) = ay;
    R.col(2) = az;
    const Vector3f centre(static_cast<float>(mid.x() + out.x() * depth * 0.5),
                          static_cast<float>(mid.y() + out.y() * depth * 0.5),
                          static_cast<float>(z - 0.5 * depth * slope));
    Surface s = Planar(SurfaceKind::kAwning, static_cast<uint32_t>(rng.Bits()),
                       centre - ax * static_cast<float>(0.5 * len), ax, -az);
    const uint32_t id = mb.AddSurface(s);
    Surface top = s;
    top.v_axis = ay;
    const uint32_t id_top = mb.AddSurface(top);
    mb.Box(centre, Vector3f(static_cast<float>(0.5 * len), static_cast<float>(0.5 * depth), 0.04f),
           R, {id, id, id_top, id, id_top, id}, true);
  };

  // Blocks: slabs (sidewalk on top, kerb faces) and buildings along the street sides.
  const double corner_depth = 13.0;
  for (size_t bi = 0; bi + 1 < bx.size(); bi += 2) {
    for (size_t bj = 0; bj + 1 < by.size(); bj += 2) {
      const double x0 = bx[bi], x1 = bx[bi + 1], y0 = by[bj], y1 = by[bj + 1];
      const bool outer_w = bi == 0, outer_e = bi + 2 == bx.size();
      const bool outer_s = bj == 0, outer_n = bj + 2 == by.size();
      const uint32_t pave_seed = static_cast<uint32_t>(rng.Bits());
      Surface top = Planar(SurfaceKind::kSidewalk, pave_seed, Vector3f::Zero(), X, Y);
      const uint32_t top_id = mb.AddSurface(top);
      const float fx0 = static_cast<float>(x0), fx1 = static_cast<float>(x1);
      const float fy0 = static_cast<float>(y0), fy1 = static_cast<float>(y1);
      const float fk = static_cast<float>(kh);
      mb.Quad(Vector3f(fx0, fy0, fk), Vector3f(fx1, fy0, fk), Vector3f(fx1, fy1, fk),
              Vector3f(fx0, fy1, fk), top_id);
      const uint32_t kerb_seed = static_cast<uint32_t>(rng.Bits());
      const Vector2d kc[4] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
      for (int k = 0; k < 4; ++k) {
        const Vector2d a = kc[k], b = kc[(k + 1) % 4];
        const Vector2d dir = (b - a).normalized();
        Surface s =
            Planar(SurfaceKind::kKerb, kerb_seed + static_cast<uint32_t>(k),
                   Vector3f(static_cast<float>(a.x()), static_cast<float>(a.y()), 0.f),
                   Vector3f(static_cast<float>(dir.x()), static_cast<float>(dir.y()), 0.f), Z);
        mb.Wall(a, b, 0.0, kh, mb.AddSurface(s));
      }

      // Building rows along the street-facing edges; inner blocks face streets on all sides.
      struct Edge {
        bool faces_street;
        Vector2d a, b;    // facade line, walking with the street (outside) on the right
        Vector2d inward;  // into the block
      };
      const Edge edges[4] = {
          {!outer_s, {x1 - sw, y0 + sw}, {x0 + sw, y0 + sw}, {0, 1}},   // south edge, faces -y
          {!outer_e, {x1 - sw, y1 - sw}, {x1 - sw, y0 + sw}, {-1, 0}},  // east edge, faces +x
          {!outer_n, {x0 + sw, y1 - sw}, {x1 - sw, y1 - sw}, {0, -1}},  // north edge, faces +y
          {!outer_w, {x0 + sw, y0 + sw}, {x0 + sw, y1 - sw}, {1, 0}},   // west edge, faces -x
      };
      for (int e = 0; e < 4; ++e) {
        const Edge& edge = edges[e];
        if (!edge.faces_street) continue;
        // East/west rows stop short of the corner buildings of the north/south rows.
        const bool ns_row = (e % 2) == 0;
        Vector2d a = edge.a, b = edge.b;
        const Vector2d dir = (b - a).normalized();
        if (!ns_row) {
          const bool has_s = !outer_s, has_n = !outer_n;
          // edge runs from y1 to y0 (east) or y0 to y1 (west)
          const double start_trim = (e == 1 ? has_n : has_s) ? corner_depth : 0.0;
          const double end_trim = (e == 1 ? has_s : has_n) ? corner_depth : 0.0;
          a += dir * start_trim;
          b -= dir * end_trim;
        }
        const double len = (b - a).dot(dir);
        if (len < o.building_width_min) continue;
        const double block_depth = ns_row ? (y1 - y0 - 2 * sw) : (x1 - x0 - 2 * sw);
        double pos = 0.0;
        while (pos < len - 1e-6) {
          double w = rng.Uniform(o.building_width_min, o.building_width_max);
          if (len - pos - w < o.building_width_min) w = len - pos;
          const double h = rng.Uniform(o.building_height_min, o.building_height_max);
          const bool corner = ns_row && (pos < 1e-6 || pos + w >= len - 1e-6);
          const double depth =
              corner ? corner_depth : std::min(rng.Uniform(10.0, 18.0), 0.5 * block_depth - 0.5);
          const double setback = rng.Bernoulli(0.3) ? rng.Uniform(0.2, 1.2) : 0.0;
          const Vector2d f0 = a + dir * pos + edge.inward * setback;
          const Vector2d f1 = a + dir * (pos + w) + edge.inward * setback;
          const Vector2d g0 = f0 + edge.inward * (depth - setback);
          const Vector2d g1 = f1 + edge.inward * (depth - setback);
          const Vector2d lo = f0.cwiseMin(f1).cwiseMin(g0).cwiseMin(g1);
          const Vector2d hi = f0.cwiseMax(f1).cwiseMax(g0).cwiseMax(g1);
          const int style = new_style();
          add_building(lo, hi, h, style, static_cast<uint32_t>(rng.Bits()));
          // Awnings over some shop fronts.
          const FacadeStyle& fs = styles_[style];
          if (fs.shops && fs.kind != FacadeKind::kGlass) {
            const int shops = static_cast<int>(w / fs.shop_length);
            for (int k = 0; k < shops; ++k) {
              if (!rng.Bernoulli(0.35)) continue;
              const Vector2d s0 = f0 + dir * (k * fs.shop_length + 0.3);
              const Vector2d s1 = f0 + dir * ((k + 1) * fs.shop_length - 0.3);
              if ((s1 - f0).dot(dir) > w - 0.3) continue;
              add_awning(s0, s1, -edge.inward, fs.ground_floor_height - 0.85);
            }
          }
          pos += w;
        }
      }
    }
  }

  // A wall of buildings around the city so that streets do not end in the void.
  {
    const double m = 8.0;
    const int style = new_style();
    const uint32_t roof_seed = static_cast<uint32_t>(rng.Bits());
    add_building({x_lo - m, y_lo - m}, {x_hi + m, y_lo}, 30.0, style, roof_seed);
    add_building({x_lo - m, y_hi}, {x_hi + m, y_hi + m}, 30.0, new_style(), roof_seed);
    add_building({x_lo - m, y_lo}, {x_lo, y_hi}, 30.0, new_style(), roof_seed);
    add_building({x_hi, y_lo}, {x_hi + m, y_hi}, 30.0, new_style(), roof_seed);
  }

  // Street furniture along every sidewalk: trees, lamps, signs, clutter.
  const uint32_t metal_seed = static_cast<uint32_t>(rng.Bits());
  auto add_lamp = [&](const Vector2d& p, const Vector2d& to_road) {
    const uint32_t side = mb.AddSurface([&] {
      Surface s;
      s.kind = SurfaceKind::kMetal;
      s.seed = metal_seed;
      s.cylinder = true;
      s.radius = 0.09f;
      s.origin =
          Vector3f(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(kh));
      return s;
    }());
    const float h = static_cast<float>(rng.Uniform(6.0, 8.0));
    const Vector3f base(static_cast<float>(p.x()), static_cast<float>(p.y()),
                        static_cast<float>(kh));
    mb.Cylinder(base, 0.09f, h, 10, side, side);
    const Vector3f dir(static_cast<float>(to_road.x()), static_cast<float>(to_road.y()), 0.f);
    Eigen::Matrix3f R;
    R.col(0) = dir;
    R.col(1) = Z.cross(dir);
    R.col(2) = Z;
    const uint32_t arm = mb.AddSurface(Planar(SurfaceKind::kMetal, metal_seed, base, dir, Z));
    mb.Box(base + dir * 0.9f + Vector3f(0.f, 0.f, h - 0.1f), Vector3f(0.95f, 0.05f, 0.05f), R,
           {arm, arm, arm, arm, arm, arm}, true);
    mb.Box(base + dir * 1.8f + Vector3f(0.f, 0.f, h - 0.2f), Vector3f(0.35f, 0.17f, 0.1f), R,
           {arm, arm, arm, arm, arm, arm}, true);
    obstacles_.push_back({p, Vector2d(0.3, 0.3), Vector2d::UnitX(), 0.0, 0.0});
  };
  auto add_sign = [&](const Vector2d& p, const Vector2d& facing) {
    const Vector3f base(static_cast<float>(p.x()), static_cast<float>(p.y()),
                        static_cast<float>(kh));
    Surface ps;
    ps.kind = SurfaceKind::kMetal;
    ps.seed = metal_seed + 1;
    ps.cylinder = true;
    ps.radius = 0.04f;
    ps.origin = base;
    const uint32_t pole = mb.AddSurface(ps);
    mb.Cylinder(base, 0.04f, 2.6f, 8, pole, pole);
    const Vector3f f(static_cast<float>(facing.x()), static_cast<float>(facing.y()), 0.f);
    Eigen::Matrix3f R;
    R.col(0) = Z.cross(f);  // plate u axis (right when facing the sign)
    R.col(1) = f;
    R.col(2) = Z;
    const Vector3f c = base + Vector3f(0.f, 0.f, 2.35f) + f * 0.06f;
    Surface face;
    face.kind = SurfaceKind::kSign;
    face.seed = static_cast<uint32_t>(rng.Bits());
    face.origin = c;
    face.u_axis = R.col(0) / 0.35f;  // seen from the front, u grows to the viewer's right
    face.v_axis = Z / 0.35f;
    const uint32_t fid = mb.AddSurface(face);
    mb.Box(c, Vector3f(0.35f, 0.015f, 0.35f), R, {pole, pole, fid, pole, pole, pole}, true);
    obstacles_.push_back({p, Vector2d(0.4, 0.2), facing.unitOrthogonal(), 0.0, 0.0});
  };
  auto add_tree = [&](const Vector2d& p) {
    const Vector3f base(static_cast<float>(p.x()), static_cast<float>(p.y()),
                        static_cast<float>(kh));
    const float trunk_h = static_cast<float>(rng.Uniform(3.6, 4.6));
    const float r = static_cast<float>(rng.Uniform(0.12, 0.2));
    Surface bark;
    bark.kind = SurfaceKind::kBark;
    bark.seed = static_cast<uint32_t>(rng.Bits());
    bark.cylinder = true;
    bark.radius = r;
    bark.origin = base;
    const uint32_t bid = mb.AddSurface(bark);
    mb.Cylinder(base, r, trunk_h + 0.8f, 10, bid, bid);
    const float cr = static_cast<float>(rng.Uniform(1.6, 2.4));
    Surface leaves;
    leaves.kind = SurfaceKind::kFoliage;
    leaves.seed = static_cast<uint32_t>(rng.Bits());
    const uint32_t lid = mb.AddSurface(leaves);
    const Vector3f c = base + Vector3f(0.f, 0.f, trunk_h + 0.55f * cr);
    mb.Blob(c, Vector3f(cr, cr, cr * 0.75f), 2, 0.35f, leaves.seed, lid);
    // A second, smaller lobe.
    const float a = static_cast<float>(rng.Uniform(0.0, 2.0 * std::numbers::pi));
    const Vector3f off(0.6f * cr * std::cos(a), 0.6f * cr * std::sin(a), 0.45f * cr);
    mb.Blob(c + off, Vector3f::Constant(0.6f * cr), 1, 0.4f, leaves.seed + 7, lid);
    const double crown_r = 1.6 * cr;
    // Lowest point of the crown: centre − z radius × (1 + the largest bump).
    obstacles_.push_back({p, Vector2d::Constant(r + 0.35), Vector2d::UnitX(), crown_r,
                          trunk_h + 0.55 * cr - 0.75 * cr * 1.45});
  };
  auto add_clutter = [&](const Vector2d& p, const Vector2d& along) {
    const int kind = rng.UniformInt(0, 4);
    const Vector3f base(static_cast<float>(p.x()), static_cast<float>(p.y()),
                        static_cast<float>(kh));
    const Vector3f ax(static_cast<float>(along.x()), static_cast<float>(along.y()), 0.f);
    Eigen::Matrix3f R;
    R.col(0) = ax;
    R.col(1) = Z.cross(ax);
    R.col(2) = Z;
    Surface s = Planar(SurfaceKind::kClutter, static_cast<uint32_t>(rng.Bits()), base, ax, Z);
    const uint32_t id = mb.AddSurface(s);
    Surface top = s;
    top.v_axis = R.col(1);
    const uint32_t tid = mb.AddSurface(top);
    const std::array<uint32_t, 6> faces = {id, id, id, id, tid, id};
    Vector2d half(0.4, 0.4);
    switch (kind) {
      case 0:  // bin
        mb.Box(base + Vector3f(0.f, 0.f, 0.5f), Vector3f(0.3f, 0.3f, 0.5f), R, faces);
        half = Vector2d(0.35, 0.35);
        break;
      case 1:  // bench: seat and back
        mb.Box(base + Vector3f(0.f, 0.f, 0.45f), Vector3f(0.9f, 0.25f, 0.04f), R, faces, true);
        mb.Box(base + R.col(1) * 0.22f + Vector3f(0.f, 0.f, 0.75f), Vector3f(0.9f, 0.03f, 0.25f), R,
               faces, true);
        mb.Box(base + Vector3f(0.f, 0.f, 0.22f) + ax * 0.8f, Vector3f(0.04f, 0.22f, 0.22f), R,
               faces);
        mb.Box(base + Vector3f(0.f, 0.f, 0.22f) - ax * 0.8f, Vector3f(0.04f, 0.22f, 0.22f), R,
               faces);
        half = Vector2d(0.95, 0.3);
        break;
      case 2:  // electrical box
        mb.Box(base + Vector3f(0.f, 0.f, 0.65f), Vector3f(0.45f, 0.2f, 0.65f), R, faces);
        half = Vector2d(0.5, 0.25);
        break;
      case 3:  // bollards
        for (int k = -1; k <= 1; ++k)
          mb.Cylinder(base + ax * (0.9f * static_cast<float>(k)), 0.08f, 0.9f, 8, id, tid);
        half = Vector2d(1.0, 0.12);
        break;
      default:  // advertising column
        mb.Cylinder(base, 0.55f, 2.8f, 14, id, tid);
        half = Vector2d(0.6, 0.6);
        break;
    }
    obstacles_.push_back({p, half, along, 0.0, 0.0});
  };

  // Sidewalk strips: for each street side, between the intersections.
  for (int axis = 0; axis < 2; ++axis) {
    const std::vector<double>& streets = axis == 0 ? street_y_ : street_x_;  // streets along x / y
    const std::vector<double>& cross = axis == 0 ? street_x_ : street_y_;
    const double lo_end = axis == 0 ? x_lo : y_lo, hi_end = axis == 0 ? x_hi : y_hi;
    for (double c : streets) {
      std::vector<double> stops = {lo_end};
      for (double x : cross) {
        stops.push_back(x - rhw - sw);
        stops.push_back(x + rhw + sw);
      }
      stops.push_back(hi_end);
      for (int side = -1; side <= 1; side += 2) {
        for (size_t k = 0; k + 1 < stops.size(); k += 2) {
          const double a0 = stops[k] + 1.0, a1 = stops[k + 1] - 1.0;
          if (a1 - a0 < 4.0) continue;
          auto at = [&](double along, double lateral) {
            return axis == 0 ? Vector2d(along, c + side * lateral)
                             : Vector2d(c + side * lateral, along);
          };
          const Vector2d to_road = axis == 0 ? Vector2d(0.0, -side) : Vector2d(-side, 0.0);
          const Vector2d along_dir = axis == 0 ? Vector2d(1.0, 0.0) : Vector2d(0.0, 1.0);
          std::vector<std::pair<double, double>> used;  // along positions and radii
          auto free_at = [&](double u, double r) {
            for (const auto& [pu, pr] : used)
              if (std::abs(pu - u) < pr + r) return false;
            return true;
          };
          // Traffic signs near both ends (by the intersections).
          if (k > 0 && rng.Bernoulli(0.7)) {
            add_sign(at(a0 + 2.0, rhw + 0.45), along_dir * -1.0);
            used.emplace_back(a0 + 2.0, 0.6);
          }
          if (k + 2 < stops.size() && rng.Bernoulli(0.7)) {
            add_sign(at(a1 - 2.0, rhw + 0.45), along_dir);
            used.emplace_back(a1 - 2.0, 0.6);
          }
          if (o.lamp_spacing > 0) {
            for (double u = a0 + rng.Uniform(2.0, o.lamp_spacing); u < a1 - 2.0;
                 u += o.lamp_spacing * rng.Uniform(0.8, 1.2)) {
              if (!free_at(u, 0.5)) continue;
              add_lamp(at(u, rhw + 0.4), to_road);
              used.emplace_back(u, 0.5);
            }
          }
          if (o.tree_spacing > 0) {
            // A stretch without trees on most sidewalks (a bus stop): room for tall vehicles.
            double stop0 = 1e18, stop1 = -1e18;
            if (a1 - a0 > 40.0 && rng.Bernoulli(0.7)) {
              stop0 = rng.Uniform(a0 + 8.0, a1 - 32.0);
              stop1 = stop0 + 24.0;
            }
            for (double u = a0 + rng.Uniform(3.0, o.tree_spacing); u < a1 - 3.0;
                 u += o.tree_spacing * rng.Uniform(0.6, 1.4)) {
              if (!free_at(u, 1.0) || (u > stop0 - 4.0 && u < stop1 + 4.0)) continue;
              add_tree(at(u, rhw + 0.9));
              used.emplace_back(u, 1.0);
            }
          }
          if (o.clutter_spacing > 0) {
            for (double u = a0 + rng.Uniform(1.0, o.clutter_spacing); u < a1 - 1.5;
                 u += o.clutter_spacing * rng.Uniform(0.5, 1.5)) {
              const bool near_facade = rng.Bernoulli(0.4);
              const double lateral = near_facade ? rhw + sw - 0.35 : rhw + 0.75;
              if (!near_facade && !free_at(u, 1.2)) continue;
              add_clutter(at(u, lateral), along_dir);
              if (!near_facade) used.emplace_back(u, 1.2);
            }
          }
        }
      }
    }
  }
}

double World::GroundHeight(double x, double y) const {
  return OnRoad(x, y) ? 0.0 : options_.kerb_height;
}

bool World::OnRoad(double x, double y) const {
  const double rhw = options_.road_half_width;
  for (double sx : street_x_)
    if (std::abs(x - sx) < rhw) return true;
  for (double sy : street_y_)
    if (std::abs(y - sy) < rhw) return true;
  return false;
}

Rgb World::GroundAlbedo(float x, float y, float fp) const {
  Rgb c = AsphaltAlbedo(Vec2f(x, y), fp, ground_seed_);
  const float rhw = static_cast<float>(options_.road_half_width);
  // Nearest street of each direction.
  int ix = -1, iy = -1;
  float lx = 1e9f, ly = 1e9f;  // signed lateral offsets
  for (size_t i = 0; i < street_x_.size(); ++i) {
    const float d = x - static_cast<float>(street_x_[i]);
    if (std::abs(d) < std::abs(lx)) {
      lx = d;
      ix = static_cast<int>(i);
    }
  }
  for (size_t j = 0; j < street_y_.size(); ++j) {
    const float d = y - static_cast<float>(street_y_[j]);
    if (std::abs(d) < std::abs(ly)) {
      ly = d;
      iy = static_cast<int>(j);
    }
  }
  const bool in_x = std::abs(lx) < rhw;  // on a north–south street
  const bool in_y = std::abs(ly) < rhw;  // on an east–west street
  if (in_x == in_y) return c;            // intersection, or off-road (below the sidewalk slabs)
  // Street coordinates: lateral l (signed, from the centreline), along a, distance to the
  // nearest intersection centre da (signed: along minus intersection).
  const float l = in_y ? ly : lx;
  const float a = in_y ? x : y;
  const float da = in_y ? lx : ly;  // offset from the nearest cross street centreline
  const float phase = in_y ? dash_phase_y_[iy] : dash_phase_x_[ix];
  const float lane_edge = static_cast<float>(options_.lane_offset + options_.lane_half_width);
  const float ada = std::abs(da);
  float paint = 0.f;
  const float w = 0.06f;
  if (ada > rhw + 3.f) {
    // Centre line: dashed mid-block, solid near the intersections.
    const float dash_len = 3.f, period = 9.f;
    float m = std::fmod(a + phase + 1000.f * period, period);
    const float dash_d = std::max(m - dash_len, -m);
    const bool solid = ada < rhw + 15.f;
    const float along_cov = solid ? 1.f : Cover(dash_d, fp);
    paint = std::max(paint, Cover(std::abs(l) - w, fp) * along_cov);
    // Lane edge lines (parking strips outside them).
    paint = std::max(paint, Cover(std::abs(std::abs(l) - lane_edge) - 0.05f, fp));
    // Parking bay ticks.
    if (std::abs(l) > lane_edge && std::abs(l) < lane_edge + 0.5f) {
      const float bay = 5.7f;
      const float mb = std::fmod(a + phase * 0.7f + 1000.f * bay, bay);
      paint = std::max(paint, Cover(std::min(mb, bay - mb) - 0.05f, fp));
    }
  }
  // Stop lines on the approach lane, 3 m before the crossing.
  const bool approach =
      (da < 0.f && l * (in_y ? -1.f : 1.f) > 0.f) || (da > 0.f && l * (in_y ? -1.f : 1.f) < 0.f);
  if (approach && std::abs(l) < lane_edge && std::abs(ada - (rhw + 3.4f)) < 0.2f) {
    paint = std::max(paint, Cover(std::abs(ada - (rhw + 3.4f)) - 0.2f, fp));
  }
  // Zebra crossing just outside the intersection, stripes parallel to the street.
  if (ada > rhw + 0.6f && ada < rhw + 2.9f && std::abs(l) < rhw - 0.4f) {
    const float sp = 1.0f;
    const float ml = std::fmod(l + 100.f * sp, sp);
    paint = std::max(paint, Cover(std::abs(ml - 0.5f * sp) - 0.25f, fp) *
                                Cover(std::max(rhw + 0.6f - ada, ada - rhw - 2.9f), fp));
  }
  if (paint > 0.f) {
    // Worn paint.
    const float wear = ValueNoise(x * 1.3f, y * 1.3f, ground_seed_ + 99) * 0.6f +
                       ValueNoise(x * 9.f, y * 9.f, ground_seed_ + 98) * 0.4f;
    paint *= Clampf(1.6f - 1.4f * wear, 0.f, 1.f);
    const Rgb white(0.86f, 0.86f, 0.82f);
    c = Mix(c, white * (0.9f + 0.1f * wear), paint);
  }
  return c;
}

Rgb World::Albedo(uint32_t surface, const Eigen::Vector3f& p, float fp) const {
  const Surface& s = surfaces_[surface];
  switch (s.kind) {
    case SurfaceKind::kGround:
      return GroundAlbedo(p.x(), p.y(), fp);
    case SurfaceKind::kSidewalk: {
      // Paving rows follow the nearest street.
      float dx = 1e9f, dy = 1e9f;
      for (double sx : street_x_) dx = std::min(dx, std::abs(p.x() - static_cast<float>(sx)));
      for (double sy : street_y_) dy = std::min(dy, std::abs(p.y() - static_cast<float>(sy)));
      const Vec2f uv = dy < dx ? Vec2f(p.x(), p.y()) : Vec2f(p.y(), p.x());
      return PavingAlbedo(uv, fp, s.seed);
    }
    default:
      break;
  }
  Vec2f uv;
  if (s.cylinder) {
    const Vector3f d = p - s.origin;
    uv = Vec2f(std::atan2(d.y(), d.x()) * s.radius, d.z());
  } else {
    const Vector3f d = p - s.origin;
    uv = Vec2f(d.dot(s.u_axis), d.dot(s.v_axis));
  }
  switch (s.kind) {
    case SurfaceKind::kKerb:
      return KerbAlbedo(uv, fp, s.seed);
    case SurfaceKind::kFacade:
      return FacadeAlbedo(styles_[s.style], uv.x(), uv.y(), s.width, fp);
    case SurfaceKind::kRoof:
      return RoofAlbedo(Vec2f(p.x(), p.y()), fp, s.seed);
    case SurfaceKind::kMetal:
      return MetalAlbedo(uv, fp, s.seed);
    case SurfaceKind::kSign:
      return SignAlbedo(uv, fp / 0.35f * 1.f, s.seed);
    case SurfaceKind::kBark:
      return BarkAlbedo(uv, fp, s.seed);
    case SurfaceKind::kFoliage:
      return FoliageAlbedo(p, fp, s.seed);
    case SurfaceKind::kClutter:
      return ClutterAlbedo(uv, fp, s.seed);
    case SurfaceKind::kAwning:
      return AwningAlbedo(uv, fp, s.seed);
    default:
      return Rgb(0.5f, 0.5f, 0.5f);
  }
}

}  // namespace dspslam::sim
