#pragma once
// Procedural albedo for every surface of the synthetic world.
//
// Goal: images with dense, distinctive corners at all scales and no pattern that repeats in a
// way that makes ORB descriptors ambiguous. Every material is a mix of
//  - hash-based multi-octave value noise (no lattice period: the hash has none), band-limited
//    to the pixel footprint so that distant surfaces do not alias or flicker;
//  - structures with per-instance variation: bricks, paving slabs and kerb stones with a shade
//    per stone, windows whose contents (glass, curtains, lights, blinds) differ per window,
//    shop signs with random glyphs, posters, graffiti, repairs and stains in the asphalt.
// Edges of structures are filtered over the footprint (box filter of a signed distance), so
// they stay sharp near the camera and fade to their mean colour far away.
//
// Colours are display values in [0, 1] (RGB); lighting multiplies them (renderer.h).
// All functions are pure and thread-safe.
#include <cstdint>
#include <cstring>

#include <Eigen/Core>

namespace dspslam::sim {

using Rgb = Eigen::Vector3f;
using Vec2f = Eigen::Vector2f;
using Vec3f = Eigen::Vector3f;

// ---- noise primitives ------------------------------------------------------------------------

/// 32-bit integer hash of lattice coordinates and a seed.
uint32_t LatticeHash(int32_t x, int32_t y, uint32_t seed);
uint32_t LatticeHash(int32_t x, int32_t y, int32_t z, uint32_t seed);
/// Uniform [0, 1) from a 32-bit hash (23 bits as the mantissa of a float in [1, 2), minus 1).
inline float Unit32(uint32_t h) {
  const uint32_t bits = 0x3f800000u | (h >> 9);
  float f;
  std::memcpy(&f, &bits, sizeof(f));
  return f - 1.f;
}

/// Smooth value noise with unit lattice spacing, in [0, 1).
float ValueNoise(float x, float y, uint32_t seed);
float ValueNoise(float x, float y, float z, uint32_t seed);

/// Fractal sum of value noise, mean 0, roughly in [-1, 1]. Octaves run from `max_wavelength`
/// down by factors of two while the wavelength exceeds twice the pixel footprint (the last one
/// fades in), amplitude gain^i; normalised by the sum of all amplitudes, so far surfaces keep
/// their mean and lose only detail. footprint = size of one pixel on the surface (metres).
float Fbm(const Vec2f& p, uint32_t seed, float max_wavelength, float footprint, float gain = 0.6f,
          int max_octaves = 9);
float Fbm(const Vec3f& p, uint32_t seed, float max_wavelength, float footprint, float gain = 0.6f,
          int max_octaves = 7);

/// Coverage in [0, 1] of a region with signed distance `sdist` (negative inside) for a pixel of
/// size `footprint`: a box-filtered step.
inline float Cover(float sdist, float footprint) {
  const float c = 0.5f - sdist * (1.f / footprint);
  return c < 0.f ? 0.f : (c > 1.f ? 1.f : c);
}
/// Signed distance to an axis-aligned rectangle [x0, x1] × [y0, y1] (negative inside).
float RectSdf(float x, float y, float x0, float y0, float x1, float y1);

inline Rgb Mix(const Rgb& a, const Rgb& b, float t) { return a + (b - a) * t; }

// ---- ground, kerb, roofs, street furniture ----------------------------------------------------

/// Asphalt at world position xy (metres): grain, aggregate, repairs, cracks, stains, manholes.
Rgb AsphaltAlbedo(const Vec2f& xy, float footprint, uint32_t seed);
/// Paving slabs in running bond: uv along / across the street (metres).
Rgb PavingAlbedo(const Vec2f& uv, float footprint, uint32_t seed);
/// Granite kerb stones: u along the kerb, v height (metres).
Rgb KerbAlbedo(const Vec2f& uv, float footprint, uint32_t seed);
Rgb RoofAlbedo(const Vec2f& uv, float footprint, uint32_t seed);
/// Painted or galvanised metal (poles, lamp arms): u around, v along (metres).
Rgb MetalAlbedo(const Vec2f& uv, float footprint, uint32_t seed);
/// Traffic sign face: uv in [-1, 1]^2 over the plate; `seed` picks the sign.
Rgb SignAlbedo(const Vec2f& uv, float footprint, uint32_t seed);
/// Tree bark: u around, v up (metres).
Rgb BarkAlbedo(const Vec2f& uv, float footprint, uint32_t seed);
/// Foliage at world position p (metres).
Rgb FoliageAlbedo(const Vec3f& p, float footprint, uint32_t seed);
/// Street clutter (bins, benches, boxes, bollards): painted surface with dirt and stickers.
Rgb ClutterAlbedo(const Vec2f& uv, float footprint, uint32_t seed);
/// Shop awning fabric.
Rgb AwningAlbedo(const Vec2f& uv, float footprint, uint32_t seed);

// ---- facades ----------------------------------------------------------------------------------

enum class FacadeKind : uint8_t { kBrick, kPlaster, kPanels, kGlass };

/// Everything that differs between buildings; drawn from a seed by MakeFacadeStyle.
struct FacadeStyle {
  FacadeKind kind = FacadeKind::kPlaster;
  Rgb wall{0.7f, 0.65f, 0.55f};
  Rgb wall2{0.6f, 0.5f, 0.4f};  ///< second tone (bricks, panels)
  Rgb trim{0.9f, 0.9f, 0.88f};  ///< sills, cornices
  Rgb frame{0.85f, 0.85f, 0.85f};
  float floor_height = 3.2f;
  float ground_floor_height = 4.0f;
  float window_pitch = 2.6f;
  float window_width = 1.2f;
  float window_height = 1.6f;
  float sill_height = 0.9f;
  float window_phase = 0.0f;
  float brick_length = 0.24f;
  float brick_height = 0.075f;
  float panel_width = 1.6f;
  float shop_length = 5.5f;
  bool shops = true;
  float graffiti = 0.3f;  ///< share of the ground-floor wall with graffiti
  uint32_t seed = 0;
};
FacadeStyle MakeFacadeStyle(uint64_t seed);

/// u along the facade from its left end (seen from outside), v above the ground (metres);
/// width = facade length (windows keep clear of the ends).
Rgb FacadeAlbedo(const FacadeStyle& style, float u, float v, float width, float footprint);

// ---- sky --------------------------------------------------------------------------------------

/// Radiance of the sky in direction `dir` (world, unit, z up): gradient, clouds, sun glow.
Rgb SkyColor(const Vec3f& dir, const Vec3f& sun_dir, uint32_t seed);

// ---- objects ----------------------------------------------------------------------------------

enum class ObjectClass : uint8_t { kCar, kBus, kMotorcycle, kPedestrian };
/// "car", "bus", "motorcycle", "pedestrian" (the shape family names).
const char* ToString(ObjectClass c);

/// How one object looks: colours and the positions of its parts in the object frame (DESIGN §5:
/// origin at the box centre, x forward, y left, z up), derived from its family parameters.
struct ObjectAppearance {
  ObjectClass cls = ObjectClass::kCar;
  Vec3f dims{4.5f, 1.8f, 1.5f};  ///< box length, width, height
  Rgb paint{0.6f, 0.1f, 0.1f};   ///< body / jacket colour
  Rgb paint2{0.9f, 0.9f, 0.9f};  ///< second colour (livery, trousers, tank)
  Rgb skin{0.8f, 0.6f, 0.5f};
  Rgb hair{0.2f, 0.12f, 0.05f};
  float belt_z = 0.0f;     ///< car: beltline height (object frame)
  float window_z0 = 0.0f;  ///< bus: window band bottom
  float window_z1 = 0.0f;  ///< bus: window band top
  float wheel_radius = 0.3f;
  float axle_front_x = 1.4f;  ///< wheel centres (x), object frame
  float axle_rear_x = -1.4f;
  float wheel_z = -0.45f;     ///< wheel centre height, object frame
  float clearance_z = -0.6f;  ///< car/bus: body underside, object frame
  uint32_t seed = 0;
};

/// Albedo of an object at p_obj (object frame) with outward normal n_obj.
Rgb ObjectAlbedo(const ObjectAppearance& a, const Vec3f& p_obj, const Vec3f& n_obj,
                 float footprint);

}  // namespace dspslam::sim
