#pragma once
// The static synthetic city: a grid of streets with blocks between them, so that a route can
// drive around a block and revisit places. Every street has two lanes with markings (dashed
// centre line, lane edge lines, stop lines and zebra crossings at the intersections), parking
// strips along both kerbs, raised sidewalks with paving, kerb stones, and building facades of
// several styles; sidewalks carry street lamps, traffic signs, trees and street clutter (bins,
// benches, electrical boxes, bollards, shop awnings). Everything is a triangle mesh with a
// surface record per triangle that selects the procedural texture (textures.h).
//
// World frame: x east, y north, z up, metres; the road surface is z = 0. Streets "along x" run
// east–west at y = street_y()[j]; streets "along y" run north–south at x = street_x()[i]; the
// intersection (i, j) is at (street_x()[i], street_y()[j]). Traffic drives on the right.
#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "sim/textures.h"

namespace dspslam::sim {

struct CityOptions {
  int streets_x = 4;              ///< number of north–south streets (along y), ≥ 2
  int streets_y = 4;              ///< number of east–west streets (along x), ≥ 2
  double block_min = 75.0;        ///< smallest distance between neighbouring street centrelines, m
  double block_max = 105.0;       ///< largest distance between neighbouring street centrelines, m
  double road_half_width = 6.0;   ///< centreline to kerb, m (two lanes and two parking strips)
  double lane_offset = 1.75;      ///< centreline to the middle of a driving lane, m
  double lane_half_width = 1.75;  ///< half width of a driving lane (its outer edge line), m
  double sidewalk_width = 4.0;    ///< kerb to facade, m
  double kerb_height = 0.15;      ///< height of the sidewalks above the road, m
  double building_height_min = 7.0;   ///< m
  double building_height_max = 28.0;  ///< m
  double building_width_min = 7.0;    ///< facade length of one building, m
  double building_width_max = 24.0;   ///< m
  double tree_spacing = 16.0;         ///< mean distance between trees along a sidewalk, m (0: none)
  double lamp_spacing = 26.0;         ///< mean distance between street lamps, m (0: none)
  double clutter_spacing = 14.0;      ///< mean distance between bins, benches, boxes, m (0: none)
  double outer_margin = 70.0;         ///< depth of the blocks beyond the outermost streets, m
  double no_parking_zone = 14.0;      ///< no parked objects this close to an intersection centre, m
};

enum class SurfaceKind : uint8_t {
  kGround,    ///< asphalt with markings (world xy)
  kSidewalk,  ///< top of a block: paving
  kKerb,      ///< vertical kerb face
  kFacade,    ///< building wall
  kRoof,
  kMetal,  ///< poles, lamp arms and heads
  kSign,   ///< traffic sign face (uv in [-1, 1]^2)
  kBark,
  kFoliage,
  kClutter,
  kAwning,
};

/// Texture mapping and material of a group of triangles.
struct Surface {
  SurfaceKind kind = SurfaceKind::kGround;
  uint32_t seed = 0;
  int style = -1;  ///< facade style index (kFacade)
  /// Planar mapping uv = ((p − origin)·u_axis, (p − origin)·v_axis); cylindrical when
  /// `cylinder` (u = angle × radius around the vertical axis through origin, v = z − origin.z).
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();
  Eigen::Vector3f u_axis = Eigen::Vector3f::UnitX();
  Eigen::Vector3f v_axis = Eigen::Vector3f::UnitY();
  float width = 0.f;   ///< facade length (kFacade)
  float radius = 0.f;  ///< cylinder radius
  bool cylinder = false;
};

/// Per-triangle shading data packed together (one cache line per hit).
struct TriangleShading {
  Eigen::Vector3f n0, n1, n2;  ///< vertex normals of the triangle's corners
  uint32_t surface = 0;        ///< static world: index into World::surfaces()
};

struct StaticMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3f> normals;  ///< one per vertex, unit, outward
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<uint32_t> surface;         ///< per triangle: index into World::surfaces()
  std::vector<TriangleShading> shading;  ///< per triangle
};

/// The footprint of a piece of street furniture (tree, pole, clutter) that objects must not
/// overlap: an oriented rectangle on the ground.
struct Obstacle {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  Eigen::Vector2d half = Eigen::Vector2d::Constant(0.3);  ///< half extents along axis / across
  Eigen::Vector2d axis = Eigen::Vector2d::UnitX();        ///< unit direction of half.x()
  double crown_radius = 0.0;  ///< trees: radius of the crown (tall objects keep clear of it)
  double crown_bottom = 0.0;  ///< trees: height of the crown's lowest point
};

class World {
 public:
  /// Throws std::invalid_argument naming the option (city.*) for bad options.
  World(const CityOptions& options, uint64_t seed);

  const CityOptions& options() const { return options_; }
  const std::vector<double>& street_x() const { return street_x_; }
  const std::vector<double>& street_y() const { return street_y_; }
  Eigen::Vector2d Intersection(int i, int j) const { return {street_x_[i], street_y_[j]}; }

  const StaticMesh& mesh() const { return mesh_; }
  const std::vector<Surface>& surfaces() const { return surfaces_; }
  const std::vector<FacadeStyle>& facade_styles() const { return styles_; }
  const std::vector<Obstacle>& obstacles() const { return obstacles_; }

  /// Albedo of surface `surface` at world point p; footprint = pixel size on the surface, m.
  Rgb Albedo(uint32_t surface, const Eigen::Vector3f& p, float footprint) const;
  /// Asphalt and road markings at a ground point.
  Rgb GroundAlbedo(float x, float y, float footprint) const;
  /// Height of the walkable surface: 0 on roads, kerb_height on blocks.
  double GroundHeight(double x, double y) const;
  /// True when (x, y) is on a road (between the kerbs of some street).
  bool OnRoad(double x, double y) const;

  /// Sun direction (unit, world, pointing to the sun) and the sky.
  const Eigen::Vector3f& sun_direction() const { return sun_; }
  Rgb Sky(const Eigen::Vector3f& dir) const { return SkyColor(dir, sun_, sky_seed_); }

  /// Axis-aligned bounds of the whole city (x0, y0, x1, y1).
  const Eigen::Vector4d& bounds() const { return bounds_; }

 private:
  void Build(uint64_t seed);

  CityOptions options_;
  std::vector<double> street_x_, street_y_;
  StaticMesh mesh_;
  std::vector<Surface> surfaces_;
  std::vector<FacadeStyle> styles_;
  std::vector<Obstacle> obstacles_;
  std::vector<float> dash_phase_x_, dash_phase_y_;  ///< per street, for the centre dashes
  Eigen::Vector3f sun_ = Eigen::Vector3f(0.5f, 0.3f, 0.8f).normalized();
  uint32_t sky_seed_ = 0;
  uint32_t ground_seed_ = 0;
  Eigen::Vector4d bounds_ = Eigen::Vector4d::Zero();
};

/// Checks city options; throws std::invalid_argument("city.<name> = <value>: expected ...").
void CheckCityOptions(const CityOptions& options);

}  // namespace dspslam::sim
