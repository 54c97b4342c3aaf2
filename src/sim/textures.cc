#include "sim/textures.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace dspslam::sim {
namespace {

inline float Clamp01(float x) { return x < 0.f ? 0.f : (x > 1.f ? 1.f : x); }
inline float Smooth(float e0, float e1, float x) {
  const float t = Clamp01((x - e0) / (e1 - e0));
  return t * t * (3.f - 2.f * t);
}
inline uint32_t LowBias(uint32_t h) {
  h ^= h >> 16;
  h *= 0x7feb352dU;
  h ^= h >> 15;
  h *= 0x846ca68bU;
  h ^= h >> 16;
  return h;
}
/// One multiply-xorshift round: enough to decorrelate lattice values (only used for noise).
[[gnu::always_inline]] inline uint32_t FastMix(uint32_t h) {
  h ^= h >> 15;
  h *= 0x2c1b3c6dU;
  h ^= h >> 12;
  h *= 0x297a2d39U;
  h ^= h >> 15;
  return h;
}
inline int32_t FloorI(float x) {
  const int32_t i = static_cast<int32_t>(x);
  return (x < static_cast<float>(i)) ? i - 1 : i;
}
/// Hash of a seed and up to three small integers (cells, indices): two multiply-xorshift rounds.
inline uint32_t H(uint32_t seed, int32_t a, int32_t b = 0, int32_t c = 0) {
  uint32_t h = (seed ^ 0x9e3779b9u) + static_cast<uint32_t>(a) * 0x8da6b343u;
  h ^= h >> 15;
  h *= 0x2c1b3c6dU;
  h += static_cast<uint32_t>(b) * 0xd8163841u + static_cast<uint32_t>(c) * 0xcb1ab31fu;
  h ^= h >> 12;
  h *= 0x297a2d39U;
  h ^= h >> 15;
  h *= 0x846ca68bU;
  h ^= h >> 16;
  return h;
}
inline float U(uint32_t seed, int32_t a, int32_t b = 0, int32_t c = 0) {
  return Unit32(H(seed, a, b, c));
}
inline Rgb Grey(float v) { return Rgb(v, v, v); }
/// Detail weight: 1 when the feature is much larger than the footprint, fading to 0 when the
/// footprint reaches the feature size.
inline float Detail(float feature, float footprint) {
  return Clamp01(2.f - 2.f * footprint / feature);
}

// Per-octave rotations and offsets break the lattice alignment between octaves.
struct OctaveFrame {
  float c, s, ox, oy, oz;
};
const std::array<OctaveFrame, 12>& OctaveFrames() {
  static const std::array<OctaveFrame, 12> frames = [] {
    std::array<OctaveFrame, 12> f{};
    for (int i = 0; i < 12; ++i) {
      const float a = 0.61f + 1.37f * static_cast<float>(i);
      f[i] = {std::cos(a), std::sin(a), 17.31f * static_cast<float>(i + 1),
              -31.77f * static_cast<float>(i + 1), 9.13f * static_cast<float>(i + 1)};
    }
    return f;
  }();
  return frames;
}

/// A 5×7 glyph from a hash: returns ink coverage at (x, y) in [0, 1]² of the character cell.
float Glyph(float x, float y, uint32_t h, float footprint_cells) {
  if (x < 0.1f || x > 0.9f || y < 0.08f || y > 0.92f) return 0.f;
  const float gx = (x - 0.1f) / 0.8f * 5.f;
  const float gy = (y - 0.08f) / 0.84f * 7.f;
  const int ix = std::min(4, static_cast<int>(gx));
  const int iy = std::min(6, static_cast<int>(gy));
  // Mirror-symmetric-ish glyphs look more like letters; keep some asymmetry.
  const int sx = (ix > 2 && (h & 1u)) ? 4 - ix : ix;
  const uint32_t bits = LowBias(h ^ 0x9e3779b9u);
  const uint32_t bits2 = LowBias(bits);
  const int bit = sx * 7 + iy;
  const bool on = bit < 32 ? ((bits >> bit) & 1u) : ((bits2 >> (bit - 32)) & 1u);
  const float ink = on ? 1.f : 0.f;
  // Far away a glyph is a grey average.
  const float w = Detail(0.2f, footprint_cells);
  return ink * w + 0.45f * (1.f - w);
}

/// A line of text along x (character cells of width char_w, height 1); 0 outside.
float TextLine(float x, float y, float char_w, uint32_t seed, float footprint_cells) {
  if (y < 0.f || y > 1.f || x < 0.f) return 0.f;
  const int ci = FloorI(x / char_w);
  const uint32_t h = H(seed, ci, 77);
  if ((h & 7u) == 0u) return 0.f;  // a space
  return Glyph(x / char_w - static_cast<float>(ci), y, h, footprint_cells / char_w);
}

Rgb HsvToRgb(float h, float s, float v) {
  h = h - std::floor(h);
  const float i = std::floor(h * 6.f);
  const float f = h * 6.f - i;
  const float p = v * (1.f - s), q = v * (1.f - f * s), t = v * (1.f - (1.f - f) * s);
  switch (static_cast<int>(i) % 6) {
    case 0:
      return {v, t, p};
    case 1:
      return {q, v, p};
    case 2:
      return {p, v, t};
    case 3:
      return {p, q, v};
    case 4:
      return {t, p, v};
    default:
      return {v, p, q};
  }
}
/// A saturated random colour (signs, graffiti, posters, clothes).
Rgb VividColor(uint32_t h) {
  return HsvToRgb(Unit32(h), 0.55f + 0.45f * Unit32(LowBias(h)),
                  0.45f + 0.5f * Unit32(LowBias(h ^ 0x1234567u)));
}

/// Graffiti: blobby letters (noise isolines) with an outline, in one or two colours.
/// Returns coverage (0 none) and writes the colour.
float Graffiti(float u, float v, float footprint, uint32_t seed, Rgb* color) {
  const float n = Fbm(Vec2f(u * 0.9f, v * 1.4f), seed, 1.6f, footprint, 0.5f, 3);
  const float level = 0.18f;
  if (n < level - 0.05f) return 0.f;
  const float edge = n - level;
  const Rgb c1 = VividColor(H(seed, 1));
  const Rgb c2 = VividColor(H(seed, 2));
  const float inner = Fbm(Vec2f(u * 3.f, v * 3.f), seed + 9, 0.5f, footprint, 0.5f, 2);
  Rgb fill = inner > 0.f ? c1 : c2;
  // Dark outline near the isoline.
  const float outline = Clamp01(1.f - std::abs(edge) / std::max(0.02f, footprint));
  *color = Mix(fill, Grey(0.05f), outline * 0.9f);
  return Cover(-edge, std::max(0.01f, footprint));
}

/// A poster: a rectangle with a coloured background, a big shape and text.
Rgb Poster(float x, float y, float w, float h, uint32_t seed, float footprint) {
  const Rgb bg = VividColor(H(seed, 3));
  const Rgb fg = VividColor(H(seed, 4));
  Rgb c = bg;
  const float cx = w * (0.3f + 0.4f * U(seed, 5)), cy = h * (0.55f + 0.2f * U(seed, 6));
  const float r = std::min(w, h) * (0.2f + 0.15f * U(seed, 7));
  const float d = std::hypot(x - cx, y - cy) - r;
  c = Mix(c, fg, Cover(d, footprint));
  const float line_h = h * 0.12f;
  for (int l = 0; l < 2; ++l) {
    const float y0 = h * (0.12f + 0.15f * static_cast<float>(l));
    const float ink =
        TextLine(x - 0.08f * w, (y - y0) / line_h, 0.7f, H(seed, 8 + l), footprint / line_h);
    c = Mix(c, l == 0 ? Grey(0.05f) : fg * 0.5f, ink);
  }
  c *= 0.9f + 0.2f * Fbm(Vec2f(x, y), seed, 0.3f, footprint, 0.6f, 3);
  return c;
}

}  // namespace

// ---- noise primitives ------------------------------------------------------------------------

uint32_t LatticeHash(int32_t x, int32_t y, uint32_t seed) {
  uint32_t h = LowBias(seed ^ (static_cast<uint32_t>(x) * 0x8da6b343u));
  return LowBias(h ^ (static_cast<uint32_t>(y) * 0xd8163841u));
}

uint32_t LatticeHash(int32_t x, int32_t y, int32_t z, uint32_t seed) {
  uint32_t h = LowBias(seed ^ (static_cast<uint32_t>(x) * 0x8da6b343u));
  h = LowBias(h ^ (static_cast<uint32_t>(y) * 0xd8163841u));
  return LowBias(h ^ (static_cast<uint32_t>(z) * 0xcb1ab31fu));
}

float ValueNoise(float x, float y, float z, uint32_t seed) {
  const int32_t ix = FloorI(x), iy = FloorI(y), iz = FloorI(z);
  const float fx = x - static_cast<float>(ix), fy = y - static_cast<float>(iy),
              fz = z - static_cast<float>(iz);
  const float sx = fx * fx * (3.f - 2.f * fx), sy = fy * fy * (3.f - 2.f * fy),
              sz = fz * fz * (3.f - 2.f * fz);
  float v[8];
  const uint32_t bx = static_cast<uint32_t>(ix) * 0x8da6b343u + seed;
  const uint32_t by = static_cast<uint32_t>(iy) * 0xd8163841u;
  const uint32_t bz = static_cast<uint32_t>(iz) * 0xcb1ab31fu;
  for (int k = 0; k < 8; ++k) {
    v[k] = Unit32(FastMix(bx + ((k & 1) ? 0x8da6b343u : 0u) + by + ((k & 2) ? 0xd8163841u : 0u) +
                          bz + ((k & 4) ? 0xcb1ab31fu : 0u)));
  }
  const float x00 = v[0] + (v[1] - v[0]) * sx, x10 = v[2] + (v[3] - v[2]) * sx;
  const float x01 = v[4] + (v[5] - v[4]) * sx, x11 = v[6] + (v[7] - v[6]) * sx;
  const float y0 = x00 + (x10 - x00) * sy, y1 = x01 + (x11 - x01) * sy;
  return y0 + (y1 - y0) * sz;
}

namespace {

[[gnu::always_inline]] inline float ValueNoise2(float x, float y, uint32_t seed) {
  const int32_t ix = FloorI(x), iy = FloorI(y);
  const float fx = x - static_cast<float>(ix), fy = y - static_cast<float>(iy);
  const float sx = fx * fx * (3.f - 2.f * fx), sy = fy * fy * (3.f - 2.f * fy);
  const uint32_t bx = static_cast<uint32_t>(ix) * 0x8da6b343u + seed;
  const uint32_t by = static_cast<uint32_t>(iy) * 0xd8163841u;
  const float v00 = Unit32(FastMix(bx + by)), v10 = Unit32(FastMix(bx + 0x8da6b343u + by));
  const float v01 = Unit32(FastMix(bx + by + 0xd8163841u));
  const float v11 = Unit32(FastMix(bx + 0x8da6b343u + by + 0xd8163841u));
  const float a = v00 + (v10 - v00) * sx;
  const float b = v01 + (v11 - v01) * sx;
  return a + (b - a) * sy;
}

/// Sum of gain^i for i < n.
inline float AmplitudeSum(float gain, int n) {
  float total = 0.f, amp = 1.f;
  for (int i = 0; i < n; ++i) {
    total += amp;
    amp *= gain;
  }
  return total;
}

}  // namespace

float ValueNoise(float x, float y, uint32_t seed) { return ValueNoise2(x, y, seed); }

namespace {

// Fractal sum shared by the 2D and 3D Fbm: octave i has wavelength max_wavelength / 2^i; it
// counts while that exceeds 3 footprints and fades in between 5 and 3 footprints.
// noise(frame, inv, octave seed) samples one octave in [0, 1].
template <typename OctaveNoise>
float FractalSum(float max_wavelength, float footprint, float gain, int max_octaves, uint32_t seed,
                 const OctaveNoise& noise) {
  const auto& frames = OctaveFrames();
  max_octaves = std::min(max_octaves, static_cast<int>(frames.size()));
  float ratio = max_wavelength / footprint;
  float sum = 0.f, amp = 1.f, inv = 1.f / max_wavelength;
  for (int i = 0; i < max_octaves && ratio > 3.f; ++i) {
    const float n =
        2.f * noise(frames[i], inv, seed + 0x632be5abu * static_cast<uint32_t>(i)) - 1.f;
    sum += (ratio < 5.f ? amp * 0.5f * (ratio - 3.f) : amp) * n;
    amp *= gain;
    inv *= 2.f;
    ratio *= 0.5f;
  }
  return sum / AmplitudeSum(gain, max_octaves);
}

}  // namespace

float Fbm(const Vec2f& p, uint32_t seed, float max_wavelength, float footprint, float gain,
          int max_octaves) {
  return FractalSum(max_wavelength, footprint, gain, max_octaves, seed,
                    [&](const OctaveFrame& f, float inv, uint32_t s) {
                      const float x = (f.c * p.x() - f.s * p.y()) * inv + f.ox;
                      const float y = (f.s * p.x() + f.c * p.y()) * inv + f.oy;
                      return ValueNoise2(x, y, s);
                    });
}

float Fbm(const Vec3f& p, uint32_t seed, float max_wavelength, float footprint, float gain,
          int max_octaves) {
  return FractalSum(max_wavelength, footprint, gain, max_octaves, seed,
                    [&](const OctaveFrame& f, float inv, uint32_t s) {
                      const float x = (f.c * p.x() - f.s * p.y()) * inv + f.ox;
                      const float y = (f.s * p.x() + f.c * p.y()) * inv + f.oy;
                      const float z = p.z() * inv + f.oz;
                      return ValueNoise(x, y, z, s);
                    });
}

float RectSdf(float x, float y, float x0, float y0, float x1, float y1) {
  const float dx = std::max(x0 - x, x - x1);
  const float dy = std::max(y0 - y, y - y1);
  if (dx <= 0.f && dy <= 0.f) return std::max(dx, dy);
  return std::hypot(std::max(dx, 0.f), std::max(dy, 0.f));
}

// ---- ground, kerb, roofs, street furniture ----------------------------------------------------

Rgb AsphaltAlbedo(const Vec2f& xy, float fp, uint32_t seed) {
  float t = 0.29f;
  t += 0.12f * (ValueNoise2(xy.x() * 0.08f, xy.y() * 0.08f, seed) - 0.5f);
  t += 0.16f * Fbm(xy, seed + 1, 0.9f, fp, 0.7f, 6);
  // Aggregate: bright and dark round stones of ~1–2 cm, one per 2.2 cm cell at most.
  const float stone = 0.022f;
  const float w_stone = Detail(stone, fp);
  if (w_stone > 0.f) {
    const int32_t sx = FloorI(xy.x() / stone), sy = FloorI(xy.y() / stone);
    const uint32_t hs = H(seed + 2, sx, sy);
    const float r = Unit32(hs);
    if (r < 0.12f || r > 0.9f) {
      const uint32_t h2 = FastMix(hs);
      const float cxs = (static_cast<float>(sx) + 0.3f + 0.4f * Unit32(h2)) * stone;
      const float cys = (static_cast<float>(sy) + 0.3f + 0.4f * Unit32(FastMix(h2))) * stone;
      const float rad = stone * (0.22f + 0.2f * static_cast<float>(h2 & 0xff) / 255.f);
      const float cov = Cover(std::hypot(xy.x() - cxs, xy.y() - cys) - rad, fp) * w_stone;
      t += (r < 0.12f ? 0.16f : -0.09f) * cov;
    }
  }
  // Repairs: one rectangle per 7 m cell at most, darker or lighter, with a seam.
  const float cell = 7.f;
  const int32_t cx = FloorI(xy.x() / cell), cy = FloorI(xy.y() / cell);
  const uint32_t hc = H(seed + 3, cx, cy);
  if (Unit32(hc) < 0.4f) {
    const uint32_t h1 = FastMix(hc + 1u), h2 = FastMix(hc + 2u), h3 = FastMix(hc + 3u);
    const float w = 1.f + 4.5f * Unit32(h1), h = 0.8f + 4.f * Unit32(h2);
    const float x0 = static_cast<float>(cx) * cell + (cell - w) * Unit32(h3);
    const float y0 = static_cast<float>(cy) * cell + (cell - h) * Unit32(FastMix(hc + 4u));
    const float d = RectSdf(xy.x(), xy.y(), x0, y0, x0 + w, y0 + h);
    const float inside = Cover(d, fp);
    const float tone = (h1 & 0xff) < 153u ? -0.085f : 0.06f;
    t += tone * inside;
    const float seam = Cover(std::abs(d) - 0.025f, fp);
    t -= 0.12f * seam * Detail(0.05f, fp);
  }
  // Cracks: thin dark isolines of a noise, only in some places.
  const float crack_gate = ValueNoise2(xy.x() * 0.25f, xy.y() * 0.25f, seed + 10);
  if (crack_gate > 0.62f) {
    const float crack_n = Fbm(xy, seed + 9, 3.f, fp, 0.55f, 3);
    const float width = 0.012f;
    const float c = Cover(std::abs(crack_n) * 1.6f - width, std::max(fp, 0.004f));
    t -= 0.14f * c * Detail(0.03f, fp) * Clamp01((crack_gate - 0.62f) * 8.f);
  }
  // Oil and water stains.
  const float stain = ValueNoise2(xy.x() * 0.6f + 3.1f, xy.y() * 0.6f - 7.7f, seed + 11);
  if (stain > 0.78f) t -= 0.1f * Smooth(0.78f, 0.84f, stain);
  // Manholes: one per 13 m cell with probability 0.25.
  const float mcell = 13.f;
  const int32_t mx = FloorI(xy.x() / mcell), my = FloorI(xy.y() / mcell);
  if (U(seed + 12, mx, my) < 0.25f) {
    const float ox = (static_cast<float>(mx) + 0.2f + 0.6f * U(seed + 13, mx, my)) * mcell;
    const float oy = (static_cast<float>(my) + 0.2f + 0.6f * U(seed + 14, mx, my)) * mcell;
    const float r = std::hypot(xy.x() - ox, xy.y() - oy);
    const float in = Cover(r - 0.34f, fp);
    if (in > 0.f) {
      // Cast-iron disc with a rim, a ring of holes and a noisy surface.
      float m = 0.22f + 0.1f * Fbm(xy, seed + 15, 0.2f, fp, 0.6f, 3);
      m -= 0.1f * Cover(std::abs(r - 0.3f) - 0.012f, fp);
      const float ang = std::atan2(xy.y() - oy, xy.x() - ox);
      const float hole = std::abs(std::fmod(ang * 12.f / 3.14159265f + 100.f, 2.f) - 1.f);
      if (r > 0.14f && r < 0.2f) m -= 0.12f * Cover(hole - 0.35f, fp / 0.17f * 3.8f);
      t = t * (1.f - in) + m * in;
    }
  }
  t = std::max(0.03f, t);
  return Rgb(t, t * 0.99f, t * 0.97f);
}

Rgb PavingAlbedo(const Vec2f& uv, float fp, uint32_t seed) {
  const float size = 0.45f + 0.3f * Unit32(LowBias(seed));
  const float row_h = size * (0.8f + 0.4f * Unit32(LowBias(seed + 1)));
  const int32_t row = FloorI(uv.y() / row_h);
  const float offset = (row & 1) ? 0.5f * size : 0.f;
  const float x = uv.x() + offset;
  const int32_t col = FloorI(x / size);
  const float lx = x - static_cast<float>(col) * size;
  const float ly = uv.y() - static_cast<float>(row) * row_h;
  const uint32_t hs = H(seed + 2, col, row);
  Rgb base(0.62f, 0.6f, 0.56f);
  const uint32_t hb = LowBias(seed + 7);
  if ((hb & 3u) == 1u)
    base = Rgb(0.58f, 0.47f, 0.42f);  // reddish pavers
  else if ((hb & 3u) == 2u)
    base = Rgb(0.5f, 0.5f, 0.5f);  // grey concrete
  float shade = 0.82f + 0.32f * Unit32(hs);
  Rgb c = base * shade;
  if (Unit32(LowBias(hs)) < 0.05f) c = Rgb(0.42f, 0.42f, 0.46f) * shade;  // replaced slab
  c *= 1.f + 0.22f * Fbm(uv, seed + 3, 0.5f, fp, 0.7f, 5);
  c *= 1.f + 0.24f * (ValueNoise(uv.x() * 0.2f, uv.y() * 0.2f, seed + 4) - 0.5f);
  // Joints.
  const float joint = 0.01f;
  const float dj = std::min(std::min(lx, size - lx), std::min(ly, row_h - ly)) - joint;
  c = Mix(c, Grey(0.18f),
          0.8f * Cover(dj, fp) * Detail(0.03f, fp) +
              0.25f * (1.f - Detail(0.03f, fp)) * 2.f * joint / size);
  // Gum spots and dirt specks.
  const float spot = 0.1f;
  const int32_t gx = FloorI(uv.x() / spot), gy = FloorI(uv.y() / spot);
  const uint32_t hg = H(seed + 5, gx, gy);
  if (Unit32(hg) < 0.04f) {
    const float ox = (static_cast<float>(gx) + 0.5f) * spot,
                oy = (static_cast<float>(gy) + 0.5f) * spot;
    const float r = 0.01f + 0.02f * Unit32(LowBias(hg));
    const float d = std::hypot(uv.x() - ox, uv.y() - oy) - r;
    c = Mix(c, Grey(0.25f), 0.7f * Cover(d, fp));
  }
  return c;
}

Rgb KerbAlbedo(const Vec2f& uv, float fp, uint32_t seed) {
  const float len = 0.8f + 0.4f * Unit32(LowBias(seed));
  const int32_t si = FloorI(uv.x() / len);
  const float lx = uv.x() - static_cast<float>(si) * len;
  const float shade = 0.75f + 0.25f * U(seed + 1, si);
  Rgb c = Rgb(0.62f, 0.62f, 0.6f) * shade;
  c *= 1.f + 0.35f * Fbm(uv, seed + 2, 0.25f, fp, 0.75f, 5);
  const float joint = std::min(lx, len - lx) - 0.006f;
  c = Mix(c, Grey(0.15f), 0.8f * Cover(joint, fp));
  // Tyre marks and dirt near the road.
  c *= 1.f - 0.25f * Clamp01(0.8f - uv.y() / 0.15f) * ValueNoise(uv.x() * 0.7f, 0.f, seed + 3);
  return c;
}

Rgb RoofAlbedo(const Vec2f& uv, float fp, uint32_t seed) {
  float t = 0.3f + 0.05f * Unit32(LowBias(seed));
  t *= 1.f + 0.3f * Fbm(uv, seed, 3.f, fp, 0.65f, 6);
  return Rgb(t, t * 0.97f, t * 0.93f);
}

Rgb MetalAlbedo(const Vec2f& uv, float fp, uint32_t seed) {
  static const Rgb kPaints[] = {
      {0.2f, 0.25f, 0.22f}, {0.45f, 0.46f, 0.47f}, {0.12f, 0.12f, 0.13f}, {0.55f, 0.56f, 0.55f}};
  Rgb c = kPaints[LowBias(seed) % 4u];
  c *= 1.f + 0.2f * Fbm(uv, seed + 1, 0.4f, fp, 0.65f, 5);
  // Stickers and tape on the lower part.
  if (uv.y() > 0.9f && uv.y() < 2.6f) {
    const float cell = 0.35f;
    const int32_t cy = FloorI(uv.y() / cell);
    const uint32_t h = H(seed + 2, cy);
    if (Unit32(h) < 0.35f) {
      const float y0 = static_cast<float>(cy) * cell + 0.05f;
      const float d =
          RectSdf(uv.x(), uv.y(), -1.f, y0, 1.f, y0 + 0.08f + 0.15f * Unit32(LowBias(h)));
      c = Mix(c, VividColor(LowBias(h ^ 5u)), Cover(d, fp));
    }
  }
  return c;
}

Rgb SignAlbedo(const Vec2f& uv, float fp, uint32_t seed) {
  const uint32_t kind = LowBias(seed) % 4u;
  const float r = uv.norm();
  const float f = fp * 2.f;
  Rgb c;
  switch (kind) {
    case 0: {  // round prohibition sign with a number
      c = Grey(0.92f);
      c = Mix(c, Rgb(0.8f, 0.08f, 0.06f), Cover(0.72f - r, f));
      const float ink =
          TextLine((uv.x() + 0.45f) / 0.9f * 2.f, (uv.y() + 0.35f) / 0.7f, 1.f, seed + 1, f);
      c = Mix(c, Grey(0.05f), r < 0.72f ? ink : 0.f);
      break;
    }
    case 1: {  // blue square with a white arrow
      c = Rgb(0.08f, 0.25f, 0.65f);
      const float shaft = RectSdf(uv.x(), uv.y(), -0.12f, -0.6f, 0.12f, 0.2f);
      const float head = std::max(std::abs(uv.x()) * 1.2f + (uv.y() - 0.65f), -uv.y() + 0.15f);
      c = Mix(c, Grey(0.95f), Cover(std::min(shaft, head), f));
      break;
    }
    case 2: {  // warning triangle
      c = Grey(0.92f);
      const float tri = std::max(std::abs(uv.x()) * 1.7f + uv.y() - 0.85f, -uv.y() - 0.8f);
      c = Mix(c, Rgb(0.8f, 0.08f, 0.06f), Cover(-tri, f) * Cover(tri + 0.3f, f));
      c = Mix(c, Grey(0.05f), Cover(RectSdf(uv.x(), uv.y(), -0.06f, -0.4f, 0.06f, 0.2f), f));
      break;
    }
    default: {  // street name plate
      c = (LowBias(seed + 3) & 1u) ? Rgb(0.05f, 0.35f, 0.15f) : Rgb(0.05f, 0.15f, 0.45f);
      const float ink =
          TextLine((uv.x() + 0.9f) / 1.8f * 8.f, (uv.y() + 0.35f) / 0.7f, 1.f, seed + 2, f * 4.f);
      c = Mix(c, Grey(0.95f), ink);
      break;
    }
  }
  c *= 1.f + 0.1f * Fbm(uv, seed + 4, 0.5f, f, 0.6f, 3);
  return c;
}

Rgb BarkAlbedo(const Vec2f& uv, float fp, uint32_t seed) {
  const float n = Fbm(Vec2f(uv.x() * 4.f, uv.y() * 0.7f), seed, 0.6f, fp * 2.f, 0.65f, 5);
  Rgb c = Rgb(0.3f, 0.22f, 0.15f) * (0.8f + 0.7f * n);
  const float lichen = ValueNoise(uv.x() * 9.f, uv.y() * 5.f, seed + 1);
  if (lichen > 0.75f) c = Mix(c, Rgb(0.45f, 0.5f, 0.3f), Smooth(0.75f, 0.8f, lichen));
  return c;
}

Rgb FoliageAlbedo(const Vec3f& p, float fp, uint32_t seed) {
  const float n = Fbm(p, seed, 1.2f, fp, 0.62f, 4);
  const Rgb dark(0.05f, 0.13f, 0.04f), light(0.32f, 0.45f, 0.12f);
  Rgb c = Mix(dark, light, Clamp01(0.5f + 1.6f * n));
  const float hue = Unit32(LowBias(seed + 3));
  c *= 0.85f + 0.3f * hue;
  c.x() *= 0.8f + 0.5f * hue;
  return c;
}

Rgb ClutterAlbedo(const Vec2f& uv, float fp, uint32_t seed) {
  static const Rgb kPaints[] = {{0.15f, 0.3f, 0.15f}, {0.5f, 0.35f, 0.2f}, {0.35f, 0.35f, 0.38f},
                                {0.6f, 0.55f, 0.1f},  {0.1f, 0.2f, 0.45f}, {0.55f, 0.15f, 0.1f}};
  Rgb c = kPaints[LowBias(seed) % 6u];
  c *= 1.f + 0.28f * Fbm(uv, seed + 1, 0.5f, fp, 0.7f, 6);
  const float cell = 0.25f;
  const int32_t cx = FloorI(uv.x() / cell), cy = FloorI(uv.y() / cell);
  const uint32_t h = H(seed + 2, cx, cy);
  if (Unit32(h) < 0.2f) {
    const float x0 = static_cast<float>(cx) * cell + 0.03f,
                y0 = static_cast<float>(cy) * cell + 0.03f;
    const float d = RectSdf(uv.x(), uv.y(), x0, y0, x0 + 0.08f + 0.12f * Unit32(LowBias(h)),
                            y0 + 0.06f + 0.1f * Unit32(LowBias(h + 1)));
    c = Mix(c, VividColor(LowBias(h + 2)), Cover(d, fp));
  }
  return c;
}

Rgb AwningAlbedo(const Vec2f& uv, float fp, uint32_t seed) {
  Rgb c = VividColor(LowBias(seed)) * 0.85f;
  c *= 1.f + 0.15f * Fbm(uv, seed + 1, 0.3f, fp, 0.6f, 4);
  const float ink = TextLine(uv.x() - 0.4f, (uv.y() - 0.05f) / 0.22f, 0.16f, seed + 2, fp / 0.22f);
  c = Mix(c, Grey(0.95f), ink);
  return c;
}

// ---- facades ----------------------------------------------------------------------------------

FacadeStyle MakeFacadeStyle(uint64_t seed64) {
  const uint32_t seed = static_cast<uint32_t>(seed64 ^ (seed64 >> 32));
  auto u = [&](int k) { return U(seed, k, 911); };
  FacadeStyle s;
  s.seed = seed;
  const float k = u(0);
  s.kind = k < 0.35f ? FacadeKind::kBrick
                     : (k < 0.7f ? FacadeKind::kPlaster
                                 : (k < 0.88f ? FacadeKind::kPanels : FacadeKind::kGlass));
  switch (s.kind) {
    case FacadeKind::kBrick: {
      static const Rgb kBricks[] = {{0.55f, 0.25f, 0.17f},
                                    {0.62f, 0.38f, 0.25f},
                                    {0.72f, 0.62f, 0.45f},
                                    {0.45f, 0.2f, 0.15f},
                                    {0.5f, 0.45f, 0.42f}};
      s.wall = kBricks[H(seed, 1) % 5u];
      s.wall2 = s.wall * (0.7f + 0.2f * u(2));
      s.trim = Rgb(0.85f, 0.83f, 0.78f) * (0.85f + 0.15f * u(3));
      break;
    }
    case FacadeKind::kPlaster: {
      s.wall = HsvToRgb(0.02f + 0.15f * u(1), 0.12f + 0.3f * u(2), 0.6f + 0.3f * u(3));
      s.wall2 = s.wall * 0.85f;
      s.trim = Mix(s.wall, Grey(0.95f), 0.6f);
      break;
    }
    case FacadeKind::kPanels: {
      s.wall = Grey(0.45f + 0.3f * u(1)) + Rgb(0.02f, 0.01f, 0.f) * u(2);
      s.wall2 = s.wall * (0.8f + 0.15f * u(3));
      s.trim = s.wall * 1.1f;
      break;
    }
    case FacadeKind::kGlass: {
      s.wall = Rgb(0.18f, 0.25f, 0.3f) * (0.7f + 0.6f * u(1));
      s.wall2 = Grey(0.25f + 0.3f * u(2));  // mullions
      s.trim = Grey(0.3f + 0.4f * u(3));
      break;
    }
  }
  s.frame = u(4) < 0.6f ? Grey(0.85f + 0.1f * u(5))
                        : (u(6) < 0.5f ? Grey(0.2f) : Rgb(0.35f, 0.22f, 0.12f));
  s.floor_height = 2.9f + 0.7f * u(7);
  s.ground_floor_height = 3.6f + 1.0f * u(8);
  s.window_pitch = 1.9f + 1.6f * u(9);
  s.window_width = std::min(s.window_pitch - 0.6f, 0.9f + 0.8f * u(10));
  s.window_height = std::min(s.floor_height - 1.1f, 1.2f + 0.7f * u(11));
  s.sill_height = 0.75f + 0.25f * u(12);
  s.window_phase = s.window_pitch * u(13);
  s.brick_length = 0.21f + 0.06f * u(14);
  s.brick_height = 0.065f + 0.02f * u(15);
  s.panel_width = 1.2f + 1.2f * u(16);
  s.shop_length = 4.f + 3.f * u(17);
  s.shops = u(18) < 0.75f;
  s.graffiti = u(19) < 0.45f ? 0.35f + 0.3f * u(20) : 0.f;
  return s;
}

namespace {

/// Glass of one window or pane: sky reflection with per-window variation.
Rgb WindowGlass(float lx, float ly, float w, float h, uint32_t hw, float fp) {
  const float kind = Unit32(hw);
  const float refl = 0.12f + 0.35f * Unit32(LowBias(hw + 1));
  Rgb c = Rgb(0.6f, 0.7f, 0.8f) * refl;
  // Diagonal reflection streak.
  c *= 0.8f +
       0.4f *
           Clamp01(std::sin((lx + ly * 0.6f) * 2.2f + Unit32(LowBias(hw + 2)) * 6.f) * 0.5f + 0.5f);
  if (kind < 0.25f) {  // curtains from the sides
    const float cw = w * (0.15f + 0.3f * Unit32(LowBias(hw + 3)));
    const float d = std::min(lx - cw, w - cw - lx);
    const Rgb curtain =
        HsvToRgb(Unit32(LowBias(hw + 4)), 0.3f, 0.55f + 0.35f * Unit32(LowBias(hw + 5)));
    c = Mix(c, curtain, Cover(d, fp));
  } else if (kind < 0.4f) {  // blind pulled down part way
    const float down = h * (0.2f + 0.7f * Unit32(LowBias(hw + 6)));
    const float d = (h - down) - ly;
    const Rgb blind = Grey(0.65f + 0.3f * Unit32(LowBias(hw + 7)));
    c = Mix(c, blind, Cover(d, fp));
  } else if (kind < 0.5f) {  // lit room with a lamp and furniture silhouettes
    c = Rgb(0.85f, 0.72f, 0.45f) * (0.7f + 0.3f * Unit32(LowBias(hw + 8)));
    const float fx = w * Unit32(LowBias(hw + 9));
    c = Mix(c, Rgb(0.25f, 0.18f, 0.1f),
            Cover(RectSdf(lx, ly, fx - 0.2f, 0.f, fx + 0.25f, h * 0.45f), fp));
  } else if (kind < 0.55f) {  // plant on the sill
    const float d = std::hypot(lx - w * 0.5f, (ly - 0.15f) * 1.4f) - 0.22f;
    c = Mix(c, Rgb(0.1f, 0.3f, 0.08f), Cover(d, fp));
  } else if (kind < 0.6f) {  // poster / sticker in the window
    const float x0 = w * 0.2f, y0 = h * 0.3f;
    c = Mix(c, VividColor(LowBias(hw + 10)),
            Cover(RectSdf(lx, ly, x0, y0, x0 + w * 0.4f, y0 + h * 0.35f), fp));
  }
  // Cross bar in some windows.
  if ((hw >> 29) == 1u) {
    c = Mix(c, Grey(0.8f), Cover(std::abs(lx - w * 0.5f) - 0.03f, fp));
  }
  return c;
}

Rgb WallBase(const FacadeStyle& s, float u, float v, float fp) {
  Rgb c;
  switch (s.kind) {
    case FacadeKind::kBrick: {
      const int32_t row = FloorI(v / s.brick_height);
      const float off = (row & 1) ? 0.5f * s.brick_length : 0.f;
      const float x = u + off;
      const int32_t col = FloorI(x / s.brick_length);
      const float lx = x - static_cast<float>(col) * s.brick_length;
      const float ly = v - static_cast<float>(row) * s.brick_height;
      const uint32_t hb = H(s.seed, col, row, 5);
      const float w = Detail(s.brick_height, fp);
      Rgb brick = Mix(s.wall, s.wall2, Unit32(hb)) * (0.85f + 0.3f * Unit32(LowBias(hb)));
      if ((hb >> 28) == 0u) brick *= 0.6f;  // burnt brick
      const Rgb mean = Mix(s.wall, s.wall2, 0.5f);
      c = Mix(mean, brick, w);
      const float mortar =
          std::min(std::min(lx, s.brick_length - lx), std::min(ly, s.brick_height - ly)) - 0.006f;
      c = Mix(c, Grey(0.7f), 0.75f * Cover(mortar, fp) * w + 0.12f * (1.f - w));
      break;
    }
    case FacadeKind::kPlaster: {
      c = s.wall * (1.f + 0.2f * (ValueNoise(u * 0.2f, v * 0.2f, s.seed + 1) - 0.5f));
      c *= 1.f + 0.14f * Fbm(Vec2f(u, v), s.seed + 2, 0.4f, fp, 0.7f, 5);
      // Flaking plaster: patches that show the bricks or a darker coat.
      const float flake = Fbm(Vec2f(u, v), s.seed + 3, 2.5f, fp, 0.55f, 3);
      if (flake > 0.32f) c = Mix(c, s.wall2 * 0.7f, Smooth(0.32f, 0.36f, flake));
      break;
    }
    case FacadeKind::kPanels: {
      const int32_t col = FloorI(u / s.panel_width);
      const float ph = s.floor_height * 0.5f;
      const int32_t row = FloorI(v / ph);
      const float lx = u - static_cast<float>(col) * s.panel_width;
      const float ly = v - static_cast<float>(row) * ph;
      const uint32_t hp = H(s.seed, col, row, 6);
      c = Mix(s.wall, s.wall2, Unit32(hp));
      c *= 1.f + 0.15f * Fbm(Vec2f(u, v), s.seed + 4, 0.6f, fp, 0.7f, 5);
      const float joint =
          std::min(std::min(lx, s.panel_width - lx), std::min(ly, ph - ly)) - 0.012f;
      c = Mix(c, Grey(0.15f), 0.8f * Cover(joint, fp));
      // Rust streaks below joints.
      const float streak = ValueNoise(u * 6.f, v * 0.4f, s.seed + 5);
      if (streak > 0.8f) c = Mix(c, Rgb(0.35f, 0.25f, 0.15f), 0.4f * Smooth(0.8f, 0.9f, streak));
      break;
    }
    case FacadeKind::kGlass: {
      const float pw = s.window_pitch * 0.7f;
      const float ph = s.floor_height;
      const int32_t col = FloorI((u - s.window_phase) / pw);
      const int32_t row = FloorI(v / ph);
      const float lx = u - s.window_phase - static_cast<float>(col) * pw;
      const float ly = v - static_cast<float>(row) * ph;
      const uint32_t hw = H(s.seed, col, row, 7);
      c = WindowGlass(lx, ly, pw, ph, hw, fp) * 0.9f + s.wall * 0.4f;
      const float mull = std::min(std::min(lx, pw - lx), std::min(ly, ph - ly)) - 0.05f;
      c = Mix(c, s.wall2, Cover(mull, fp));
      // Spandrel band at each floor slab.
      c = Mix(c, s.trim, Cover(std::abs(ly - 0.4f) - 0.4f, fp));
      break;
    }
  }
  // Grime: darker near the ground and in streaks.
  c *= 1.f - 0.25f * Clamp01(1.f - v / 0.8f);
  c *= 1.f + 0.1f * Fbm(Vec2f(u, v), s.seed + 8, 0.15f, fp, 0.7f, 2);
  return c;
}

}  // namespace

Rgb FacadeAlbedo(const FacadeStyle& s, float u, float v, float width, float fp) {
  Rgb c = WallBase(s, u, v, fp);
  const bool glass = s.kind == FacadeKind::kGlass;
  const float gf = s.ground_floor_height;
  if (v >= gf && !glass) {
    // Upper floors: a window grid whose contents vary per window.
    const float fv = v - gf;
    const int32_t floor_i = FloorI(fv / s.floor_height);
    const float ly = fv - static_cast<float>(floor_i) * s.floor_height;
    const int32_t col = FloorI((u - s.window_phase) / s.window_pitch);
    const float lx = u - s.window_phase - static_cast<float>(col) * s.window_pitch;
    const float x0 = 0.5f * (s.window_pitch - s.window_width);
    const float x1 = x0 + s.window_width;
    const float y0 = s.sill_height, y1 = s.sill_height + s.window_height;
    const float wu0 = u - lx + x0;  // window left edge in facade u
    const uint32_t hw = H(s.seed, col, floor_i, 9);
    const bool skip = wu0 < 0.6f || wu0 + s.window_width > width - 0.6f || (hw >> 27) == 0u;
    // Cornice / floor band.
    const float band = std::abs(ly - 0.05f) - 0.06f;
    c = Mix(c, s.trim * 0.95f, 0.7f * Cover(band, fp) * (floor_i > 0 ? 1.f : 0.f));
    if (!skip) {
      const float d = RectSdf(lx, ly, x0, y0, x1, y1);
      const float frame_w = 0.07f;
      if (d < frame_w + fp) {
        const Rgb glass_c =
            WindowGlass(lx - x0 - frame_w, ly - y0 - frame_w, s.window_width - 2.f * frame_w,
                        s.window_height - 2.f * frame_w, hw, fp);
        Rgb w = Mix(s.frame, glass_c, Cover(d + frame_w, fp));
        c = Mix(c, w, Cover(d, fp));
      }
      // Sill below the window, with a dirt streak under it.
      const float sill = RectSdf(lx, ly, x0 - 0.08f, y0 - 0.08f, x1 + 0.08f, y0);
      c = Mix(c, s.trim, Cover(sill, fp));
      if (ly < y0 - 0.08f && lx > x0 && lx < x1) {
        const float streak = ValueNoise(u * 8.f, 0.f, s.seed + 10);
        c *= 1.f - 0.2f * streak * Clamp01((ly - (y0 - 1.2f)) / 1.1f);
      }
      // Air conditioner boxes under some windows.
      if ((hw & 15u) == 3u) {
        const float ac = RectSdf(lx, ly, x1 - 0.75f, y0 - 0.55f, x1 - 0.05f, y0 - 0.1f);
        c = Mix(c, Grey(0.82f), Cover(ac, fp));
        c = Mix(c, Grey(0.3f), Cover(std::abs(ac + 0.08f) - 0.015f, fp) * Cover(ac, fp));
      }
    }
  } else if (v < gf) {
    // Ground floor: shops with signs and display windows, or a plain wall with doors.
    const int32_t shop = FloorI(u / s.shop_length);
    const float lx = u - static_cast<float>(shop) * s.shop_length;
    const uint32_t hs = H(s.seed, shop, 0, 11);
    const bool is_shop = s.shops && (hs & 7u) != 0u && u > 0.5f && u < width - 0.5f;
    if (is_shop) {
      const float sign_y0 = gf - 1.05f, sign_y1 = gf - 0.3f;
      const Rgb sign_bg =
          (hs >> 20) & 1u ? VividColor(LowBias(hs)) : Grey(0.1f + 0.8f * Unit32(LowBias(hs + 1)));
      const float sign_d = RectSdf(lx, v, 0.15f, sign_y0, s.shop_length - 0.15f, sign_y1);
      if (sign_d < fp) {
        Rgb sc = sign_bg;
        const float ink = TextLine(lx - 0.4f, (v - sign_y0 - 0.12f) / (sign_y1 - sign_y0 - 0.24f),
                                   0.42f, LowBias(hs + 2), fp / 0.5f);
        const Rgb ink_c = sign_bg.sum() > 1.4f ? Grey(0.05f) : Grey(0.95f);
        sc = Mix(sc, ink_c, ink);
        c = Mix(c, sc, Cover(sign_d, fp));
      }
      const float door_x0 = 0.4f + (s.shop_length - 1.8f) * Unit32(LowBias(hs + 3));
      const float win_d = RectSdf(lx, v, 0.3f, 0.45f, s.shop_length - 0.3f, sign_y0 - 0.2f);
      if (win_d < fp) {
        // Display: goods (colourful blobs on shelves), reflections, stickers.
        const float shelf_h = 0.45f;
        const int32_t shelf = FloorI((v - 0.45f) / shelf_h);
        const float item_w = 0.12f + 0.15f * Unit32(LowBias(hs + 4));
        const int32_t item = FloorI(lx / item_w);
        const uint32_t hi = H(s.seed, shop * 131 + item, shelf, 12);
        Rgb goods = VividColor(hi) * (0.5f + 0.4f * Unit32(LowBias(hi)));
        const float ly = v - 0.45f - static_cast<float>(shelf) * shelf_h;
        const float item_d = RectSdf(lx - static_cast<float>(item) * item_w, ly, 0.02f, 0.04f,
                                     item_w - 0.02f, 0.08f + 0.3f * Unit32(LowBias(hi + 1)));
        Rgb disp = Mix(Grey(0.12f), goods, Cover(item_d, fp) * ((hi & 3u) != 0u ? 1.f : 0.f));
        disp =
            Mix(disp, Grey(0.55f), 0.25f * Clamp01(std::sin(lx * 1.3f + v * 0.8f) * 0.5f + 0.5f));
        const float door_d = RectSdf(lx, v, door_x0, 0.f, door_x0 + 1.1f, sign_y0 - 0.2f);
        disp = Mix(disp, Rgb(0.2f, 0.15f, 0.1f) * 0.8f,
                   Cover(door_d, fp) * ((hs >> 12) & 1u ? 1.f : 0.3f));
        Rgb framed = Mix(Grey(0.2f), disp, Cover(win_d + 0.05f, fp));
        c = Mix(c, framed, Cover(win_d, fp));
      }
    } else {
      // Plain wall: a door, posters, graffiti.
      const float door_x0 = 0.8f + (s.shop_length - 2.2f) * Unit32(LowBias(hs + 5));
      if ((hs & 1u) && u > 0.5f && u < width - 1.6f) {
        const float door_d = RectSdf(lx, v, door_x0, 0.f, door_x0 + 1.2f, 2.3f);
        const Rgb door_c =
            (hs & 2u) ? Rgb(0.3f, 0.18f, 0.1f) : Grey(0.2f + 0.5f * Unit32(LowBias(hs + 6)));
        Rgb d = door_c * (1.f + 0.15f * Fbm(Vec2f(lx, v), s.seed + 13, 0.4f, fp, 0.6f, 4));
        d = Mix(d, Grey(0.75f), Cover(std::hypot(lx - door_x0 - 1.f, v - 1.05f) - 0.04f, fp));
        c = Mix(c, d, Cover(door_d, fp));
      }
      if (((hs >> 8) & 3u) == 1u) {
        const float px0 = 0.3f + 2.f * Unit32(LowBias(hs + 7));
        const float pw = 0.6f + 0.5f * Unit32(LowBias(hs + 8)),
                    ph = 0.85f + 0.3f * Unit32(LowBias(hs + 9));
        const float pd = RectSdf(lx, v, px0, 1.f, px0 + pw, 1.f + ph);
        if (pd < fp)
          c = Mix(c, Poster(lx - px0, v - 1.f, pw, ph, LowBias(hs + 10), fp), Cover(pd, fp));
      }
    }
    if (s.graffiti > 0.f && v < 2.5f) {
      const float gate = ValueNoise(u * 0.25f, 0.f, s.seed + 14);
      if (gate < s.graffiti) {
        Rgb gc = Rgb::Zero();
        const float cov =
            Graffiti(u, v, fp, s.seed + 15 + static_cast<uint32_t>(FloorI(u / 4.f)), &gc);
        c = Mix(c, gc, cov * Clamp01((s.graffiti - gate) * 10.f));
      }
    }
  }
  // Drainpipes near the ends, and a cornice at the top.
  const float pipe = std::min(std::abs(u - 0.25f), std::abs(u - (width - 0.25f))) - 0.05f;
  c = Mix(c, Grey(0.3f), Cover(pipe, fp) * Detail(0.1f, fp));
  return c;
}

// ---- sky --------------------------------------------------------------------------------------

Rgb SkyColor(const Vec3f& dir, const Vec3f& sun, uint32_t seed) {
  const float e = dir.z();
  const Rgb horizon(0.78f, 0.84f, 0.9f), zenith(0.32f, 0.5f, 0.82f);
  Rgb c = Mix(horizon, zenith, std::sqrt(Clamp01(e)));
  if (e > 0.01f) {
    const float inv = 1.f / (e + 0.08f);
    const Vec2f q(dir.x() * inv, dir.y() * inv);
    const float n = Fbm(q, seed, 3.f, 0.002f, 0.55f, 3);
    const float cloud = Smooth(0.05f, 0.45f, n);
    c = Mix(c, Grey(0.93f) * (0.85f + 0.2f * n), cloud * 0.85f);
  } else {
    c = horizon;
  }
  const float s = std::max(0.f, dir.dot(sun));
  if (s > 0.8f) {
    const float s2 = s * s, s4 = s2 * s2, s8 = s4 * s4, s16 = s8 * s8;
    const float s400 = s > 0.985f ? std::pow(s, 400.f) : 0.f;
    c += Rgb(1.f, 0.95f, 0.8f) * (0.6f * s400 + 0.15f * s16);
  }
  return c;
}

// ---- objects ----------------------------------------------------------------------------------

const char* ToString(ObjectClass c) {
  switch (c) {
    case ObjectClass::kCar:
      return "car";
    case ObjectClass::kBus:
      return "bus";
    case ObjectClass::kMotorcycle:
      return "motorcycle";
    case ObjectClass::kPedestrian:
      return "pedestrian";
  }
  return "?";
}

namespace {

/// Tyre and rim around a wheel centre at (ax, wz) in the x–z plane; returns coverage of the
/// wheel (0 outside) and writes its colour.
float Wheel(const ObjectAppearance& a, const Vec3f& p, float ax, float fp, Rgb* color) {
  const float dx = p.x() - ax, dz = p.z() - a.wheel_z;
  const float r = std::hypot(dx, dz);
  const float R = a.wheel_radius;
  if (r > R * 1.04f) return 0.f;
  Rgb c = Grey(0.05f) * (1.f + 0.3f * Fbm(Vec2f(r * 20.f, std::atan2(dz, dx) * 3.f), a.seed + 1,
                                          1.f, fp * 20.f, 0.6f, 3));
  const float outer = std::abs(p.y()) > 0.5f * a.dims.y() - 0.12f * a.dims.y() ? 1.f : 0.f;
  if (r < 0.62f * R && outer > 0.f) {
    const float ang = std::atan2(dz, dx);
    const int spokes = 5 + static_cast<int>(a.seed % 4u);
    const float sp = std::abs(std::sin(ang * static_cast<float>(spokes) * 0.5f));
    Rgb rim = Grey(0.68f);
    if (r > 0.18f * R && r < 0.55f * R)
      rim = Mix(rim, Grey(0.12f), Cover(0.55f - sp, 2.f * fp / std::max(r, 0.05f)));
    rim = Mix(rim, Grey(0.3f), Cover(r - 0.06f * R, fp));
    c = Mix(c, rim, Cover(r - 0.62f * R, fp));
  }
  *color = c;
  return 1.f;
}

Rgb Plate(float x, float y, float fp, uint32_t seed) {
  // x in [0, 0.52], y in [0, 0.11]: EU plate.
  Rgb c = Grey(0.92f);
  c = Mix(c, Rgb(0.1f, 0.2f, 0.6f), Cover(x - 0.045f, fp));
  const float ink = TextLine(x - 0.06f, (y - 0.015f) / 0.08f, 0.062f, seed, fp / 0.08f);
  return Mix(c, Grey(0.05f), ink);
}

Rgb CarAlbedo(const ObjectAppearance& a, const Vec3f& p, const Vec3f& n, float fp) {
  const float L = a.dims.x(), W = a.dims.y(), Hh = a.dims.z();
  Rgb wheel;
  if (p.z() < a.wheel_z + a.wheel_radius * 1.05f && std::abs(n.y()) > 0.2f) {
    if (Wheel(a, p, a.axle_front_x, fp, &wheel) > 0.f ||
        Wheel(a, p, a.axle_rear_x, fp, &wheel) > 0.f)
      return wheel;
  }
  if (p.z() < a.clearance_z + 0.04f) return Grey(0.08f);
  Rgb paint = a.paint * (1.f + 0.05f * Fbm(p, a.seed + 2, 1.f, fp, 0.6f, 3));
  // Dirt towards the bottom.
  const float zg = p.z() + 0.5f * Hh;
  paint = Mix(paint, Rgb(0.3f, 0.27f, 0.22f),
              0.35f * Clamp01(1.f - zg / 0.45f) *
                  (0.5f + 0.5f * ValueNoise(p.x() * 3.f, p.z() * 6.f, a.seed + 3)));
  // Greenhouse: glass above the beltline except the roof top.
  if (p.z() > a.belt_z + 0.03f && !(n.z() > 0.75f && p.z() > 0.5f * Hh - 0.12f)) {
    Rgb glass = Rgb(0.05f, 0.06f, 0.08f) +
                Rgb(0.45f, 0.5f, 0.55f) * (0.06f + 0.22f * Clamp01(n.z() + 0.2f));
    glass *= 0.8f + 0.4f * ValueNoise(p.x() * 1.5f + p.z(), p.y() * 1.5f, a.seed + 4);
    // Pillars on the sides (B pillar in the middle of the greenhouse).
    if (std::abs(n.y()) > 0.5f) {
      const float mid = 0.5f * (a.axle_front_x + a.axle_rear_x) + 0.08f * L;
      glass = Mix(glass, Grey(0.06f), Cover(std::abs(p.x() - mid) - 0.06f, fp));
      // Seal line just above the belt.
      glass = Mix(glass, Grey(0.04f), Cover(std::abs(p.z() - a.belt_z - 0.05f) - 0.015f, fp));
    }
    return glass;
  }
  Rgb c = paint;
  // Front: headlights, grille, plate; rear: tail lights, plate.
  const float band_lo = a.belt_z - 0.28f, band_hi = a.belt_z - 0.06f;
  const float ay = std::abs(p.y());
  if (n.x() > 0.45f && p.x() > 0.5f * L - 0.5f) {
    const float light = RectSdf(ay, p.z(), 0.5f * W - 0.45f, band_lo, 0.5f * W - 0.08f, band_hi);
    c = Mix(c, Rgb(0.93f, 0.93f, 0.86f), Cover(light, fp));
    c = Mix(c, Grey(0.2f), Cover(std::abs(light + 0.03f) - 0.01f, fp) * Cover(light, fp));
    const float grille =
        RectSdf(ay, p.z(), 0.f, band_lo - 0.05f, 0.5f * W - 0.55f, band_hi - 0.04f);
    Rgb g = Grey(0.07f);
    g = Mix(
        g, Grey(0.35f),
        Cover(std::abs(std::fmod(p.z() + 5.f, 0.045f) - 0.0225f) - 0.006f, fp) * Detail(0.04f, fp));
    c = Mix(c, g, Cover(grille, fp));
    const float pz0 = -0.5f * Hh + 0.3f;
    const float plate = RectSdf(p.y(), p.z(), -0.26f, pz0, 0.26f, pz0 + 0.11f);
    if (plate < fp) c = Mix(c, Plate(0.26f - p.y(), p.z() - pz0, fp, a.seed + 5), Cover(plate, fp));
  } else if (n.x() < -0.45f && p.x() < -0.5f * L + 0.5f) {
    const float light = RectSdf(ay, p.z(), 0.5f * W - 0.4f, band_lo, 0.5f * W - 0.06f, band_hi);
    c = Mix(c, Rgb(0.75f, 0.06f, 0.05f), Cover(light, fp));
    c = Mix(c, Rgb(0.95f, 0.6f, 0.2f),
            Cover(RectSdf(ay, p.z(), 0.5f * W - 0.4f, band_lo, 0.5f * W - 0.3f, band_hi), fp));
    const float pz0 = a.belt_z - 0.45f;
    const float plate = RectSdf(p.y(), p.z(), -0.26f, pz0, 0.26f, pz0 + 0.11f);
    if (plate < fp) c = Mix(c, Plate(p.y() + 0.26f, p.z() - pz0, fp, a.seed + 6), Cover(plate, fp));
  } else if (std::abs(n.y()) > 0.55f) {
    // Door seams and handles.
    const float x_a = a.axle_front_x - a.wheel_radius - 0.12f;
    const float x_b = 0.5f * (a.axle_front_x + a.axle_rear_x) + 0.08f * L;
    const float x_c = a.axle_rear_x + a.wheel_radius + 0.1f;
    if (p.z() > a.clearance_z + 0.1f) {
      const float seam =
          std::min(std::min(std::abs(p.x() - x_a), std::abs(p.x() - x_b)), std::abs(p.x() - x_c)) -
          0.006f;
      c = Mix(c, paint * 0.35f, Cover(seam, fp));
      const float hz = a.belt_z - 0.1f;
      const float h1 = RectSdf(p.x(), p.z(), x_b - 0.28f, hz - 0.02f, x_b - 0.12f, hz + 0.02f);
      const float h2 = RectSdf(p.x(), p.z(), x_c - 0.28f, hz - 0.02f, x_c - 0.12f, hz + 0.02f);
      c = Mix(c, paint * 0.5f + Grey(0.1f), Cover(std::min(h1, h2), fp));
    }
    // Side indicator / rub strip.
    c = Mix(c, Grey(0.12f), Cover(std::abs(p.z() - (a.clearance_z + 0.2f)) - 0.02f, fp) * 0.8f);
  }
  return c;
}

Rgb BusAlbedo(const ObjectAppearance& a, const Vec3f& p, const Vec3f& n, float fp) {
  const float L = a.dims.x(), W = a.dims.y(), Hh = a.dims.z();
  Rgb wheel;
  if (p.z() < a.wheel_z + a.wheel_radius * 1.05f && std::abs(n.y()) > 0.2f) {
    if (Wheel(a, p, a.axle_front_x, fp, &wheel) > 0.f ||
        Wheel(a, p, a.axle_rear_x, fp, &wheel) > 0.f)
      return wheel;
  }
  if (p.z() < a.clearance_z + 0.04f) return Grey(0.08f);
  if (n.z() > 0.7f && p.z() > 0.5f * Hh - 0.2f)
    return Grey(0.75f) * (1.f + 0.1f * Fbm(p, a.seed, 1.f, fp, 0.6f, 3));
  Rgb c = a.paint * (1.f + 0.05f * Fbm(p, a.seed + 2, 1.f, fp, 0.6f, 3));
  // Livery stripe under the windows.
  c = Mix(c, a.paint2, Cover(std::abs(p.z() - (a.window_z0 - 0.3f)) - 0.1f, fp));
  const bool side = std::abs(n.y()) > 0.5f;
  const bool front = n.x() > 0.4f && p.x() > 0.5f * L - 0.5f;
  const bool back = n.x() < -0.4f && p.x() < -0.5f * L + 0.5f;
  if (side) {
    const float pitch = 1.25f + 0.4f * Unit32(LowBias(a.seed + 3));
    if (p.z() > a.window_z0 && p.z() < a.window_z1) {
      const int32_t pane = FloorI((p.x() + 0.5f * L) / pitch);
      const float lx = p.x() + 0.5f * L - static_cast<float>(pane) * pitch;
      Rgb g = WindowGlass(lx, p.z() - a.window_z0, pitch, a.window_z1 - a.window_z0,
                          H(a.seed, pane, p.y() > 0.f ? 1 : 0, 21), fp) *
              0.6f;
      g = Mix(g, Grey(0.05f), Cover(std::min(lx, pitch - lx) - 0.06f, fp));
      c = Mix(c, g, Cover(std::min(p.z() - a.window_z0, a.window_z1 - p.z()) * -1.f, fp));
    } else if (p.z() < a.window_z0 - 0.45f && p.z() > a.clearance_z + 0.25f &&
               (LowBias(a.seed + 4) & 1u)) {
      // Advert panel between the axles.
      const float x0 = a.axle_rear_x + a.wheel_radius + 0.3f,
                  x1 = a.axle_front_x - a.wheel_radius - 1.2f;
      const float z0 = a.clearance_z + 0.25f, z1 = a.window_z0 - 0.45f;
      if (x1 > x0 && p.x() > x0 && p.x() < x1)
        c = Poster(p.x() - x0, p.z() - z0, x1 - x0, z1 - z0, a.seed + 5 + (p.y() > 0.f), fp);
    }
    // Doors on the right side (y < 0): front door and middle door.
    if (p.y() < 0.f) {
      const float d1 = RectSdf(p.x(), p.z(), 0.5f * L - 2.3f, a.clearance_z + 0.05f,
                               0.5f * L - 1.2f, a.window_z1);
      const float mid = 0.5f * (a.axle_front_x + a.axle_rear_x);
      const float d2 =
          RectSdf(p.x(), p.z(), mid - 0.6f, a.clearance_z + 0.05f, mid + 0.6f, a.window_z1);
      const float d = std::min(d1, d2);
      Rgb door =
          Rgb(0.1f, 0.12f, 0.14f) + Grey(0.15f) * ValueNoise(p.x() * 2.f, p.z() * 2.f, a.seed + 6);
      door = Mix(door, Grey(0.6f), Cover(std::abs(d + 0.05f) - 0.015f, fp));
      c = Mix(c, door, Cover(d, fp));
    }
  } else if (front) {
    if (p.z() > a.window_z0 - 0.5f) {
      Rgb g =
          Rgb(0.08f, 0.1f, 0.12f) + Grey(0.2f) * ValueNoise(p.y() * 1.5f, p.z() * 1.5f, a.seed + 7);
      // Destination display.
      const float top = 0.5f * Hh - 0.12f;
      const float disp = RectSdf(p.y(), p.z(), -0.5f * W + 0.3f, top - 0.28f, 0.5f * W - 0.3f, top);
      if (disp < fp) {
        const float ink = TextLine(0.5f * W - 0.4f - p.y(), (p.z() - top + 0.25f) / 0.22f, 0.14f,
                                   a.seed + 8, fp / 0.22f);
        g = Mix(g, Mix(Grey(0.03f), Rgb(1.f, 0.6f, 0.1f), ink), Cover(disp, fp));
      }
      c = Mix(c, g, Cover(std::abs(p.y()) - (0.5f * W - 0.1f), fp));
    } else {
      const float ay = std::abs(p.y());
      const float z0 = a.clearance_z + 0.25f;
      const float light = RectSdf(ay, p.z(), 0.5f * W - 0.5f, z0, 0.5f * W - 0.12f, z0 + 0.18f);
      c = Mix(c, Rgb(0.93f, 0.93f, 0.86f), Cover(light, fp));
      const float plate = RectSdf(p.y(), p.z(), -0.26f, z0, 0.26f, z0 + 0.11f);
      if (plate < fp)
        c = Mix(c, Plate(0.26f - p.y(), p.z() - z0, fp, a.seed + 9), Cover(plate, fp));
    }
  } else if (back) {
    const float ay = std::abs(p.y());
    const float z0 = a.clearance_z + 0.3f;
    const float light = RectSdf(ay, p.z(), 0.5f * W - 0.35f, z0, 0.5f * W - 0.1f, z0 + 0.5f);
    c = Mix(c, Rgb(0.75f, 0.06f, 0.05f), Cover(light, fp));
    if (p.z() > a.window_z0) {
      c = Mix(c, Rgb(0.08f, 0.1f, 0.12f), Cover(ay - (0.5f * W - 0.25f), fp));
    } else if (p.z() > a.clearance_z + 0.7f && (LowBias(a.seed + 10) & 1u)) {
      c = Mix(c,
              Poster(p.y() + 0.5f * W - 0.3f, p.z() - a.clearance_z - 0.7f, W - 0.6f, 0.9f,
                     a.seed + 11, fp),
              Cover(RectSdf(p.y(), p.z(), -0.5f * W + 0.3f, a.clearance_z + 0.7f, 0.5f * W - 0.3f,
                            a.clearance_z + 1.6f),
                    fp));
    }
  }
  return c;
}

Rgb MotorcycleAlbedo(const ObjectAppearance& a, const Vec3f& p, const Vec3f& n, float fp) {
  const float L = a.dims.x(), Hh = a.dims.z();
  Rgb wheel;
  if (std::abs(p.y()) < 0.15f) {
    if (Wheel(a, p, a.axle_front_x, fp, &wheel) > 0.f ||
        Wheel(a, p, a.axle_rear_x, fp, &wheel) > 0.f)
      return wheel;
  }
  const float zg = p.z() + 0.5f * Hh;
  const float seat_z = 0.78f * Hh;
  // Tank and fairing: paint; seat: black; engine: metal; the rest: dark frame and chrome.
  if (zg > 0.62f * Hh && p.x() > -0.05f * L && p.x() < 0.28f * L) {
    Rgb c = a.paint * (1.f + 0.08f * Fbm(p, a.seed + 2, 0.5f, fp, 0.6f, 3));
    c = Mix(c, a.paint2, Cover(std::abs(p.z() - (0.72f * Hh - 0.5f * Hh)) - 0.025f, fp));
    return c;
  }
  if (zg > seat_z - 0.1f && zg < seat_z + 0.06f && p.x() < -0.02f * L) {
    return Grey(0.07f) * (1.f + 0.4f * Fbm(p, a.seed + 3, 0.1f, fp, 0.6f, 3));
  }
  if (zg < 0.58f * Hh && zg > 0.22f * Hh && std::abs(p.x()) < 0.22f * L) {
    Rgb m = Grey(0.45f) * (1.f + 0.3f * Fbm(p, a.seed + 4, 0.15f, fp, 0.7f, 4));
    m = Mix(m, Grey(0.15f),
            Cover(std::abs(std::fmod(zg + 10.f, 0.05f) - 0.025f) - 0.008f, fp) * Detail(0.04f, fp));
    return m;
  }
  if (zg > 0.85f * Hh && p.x() > 0.25f * L) {
    // Headlight and handlebar area.
    if (n.x() > 0.5f) return Rgb(0.95f, 0.95f, 0.85f);
    return Grey(0.1f);
  }
  if (p.y() < -0.08f && zg < 0.4f * Hh && p.x() < 0.f) return Grey(0.72f);  // exhaust (chrome)
  return Grey(0.12f) * (1.f + 0.5f * Fbm(p, a.seed + 5, 0.2f, fp, 0.6f, 3));
}

Rgb PedestrianAlbedo(const ObjectAppearance& a, const Vec3f& p, const Vec3f& n, float fp) {
  const float Hh = a.dims.z();
  const float zg = (p.z() + 0.5f * Hh) / Hh;  // 0 at the soles, 1 at the top of the head
  const float cloth = 1.f + 0.15f * Fbm(p, a.seed + 1, 0.12f, fp, 0.7f, 4);
  if (zg < 0.055f) return Grey(0.08f + 0.5f * Unit32(LowBias(a.seed + 2))) * cloth;  // shoes
  if (zg < 0.48f) return a.paint2 * cloth;                                           // trousers
  if (zg > 0.845f) {
    // Head: hair on top and at the back, a face in front.
    const bool hair = zg > 0.95f || (p.x() < -0.02f && zg > 0.87f) || (n.x() < -0.3f && zg > 0.86f);
    if (hair) return a.hair * (1.f + 0.3f * Fbm(p, a.seed + 3, 0.05f, fp, 0.6f, 3));
    Rgb face = a.skin;
    // Eyes and mouth as dark spots on the front.
    if (n.x() > 0.5f) {
      const float ez = 0.915f * Hh - 0.5f * Hh;
      const float e =
          std::min(std::hypot(p.y() - 0.032f, p.z() - ez), std::hypot(p.y() + 0.032f, p.z() - ez)) -
          0.012f;
      face = Mix(face, Grey(0.1f), Cover(e, fp));
      face = Mix(face, Rgb(0.5f, 0.25f, 0.22f),
                 Cover(RectSdf(p.y(), p.z(), -0.025f, ez - 0.075f, 0.025f, ez - 0.062f), fp));
    }
    return face;
  }
  if (zg > 0.815f) return a.skin * 0.9f;  // neck
  // Torso and arms; hands at the ends of the arms.
  const float arm = std::abs(p.y()) > 0.17f ? 1.f : 0.f;
  if (arm > 0.f && zg < 0.56f) return a.skin * 0.95f;
  Rgb c = a.paint * cloth;
  // Jacket zip / buttons and a logo.
  if (n.x() > 0.4f && arm == 0.f) {
    c = Mix(c, c * 0.5f, Cover(std::abs(p.y()) - 0.008f, fp));
    const float lz = 0.7f * Hh - 0.5f * Hh;
    const float logo = std::hypot(p.y() - 0.07f, p.z() - lz) - 0.035f;
    c = Mix(c, VividColor(LowBias(a.seed + 4)), Cover(logo, fp) * ((a.seed & 1u) ? 1.f : 0.f));
  }
  // Backpack straps.
  if ((a.seed & 6u) == 2u && n.x() < -0.3f)
    c = Mix(c, Grey(0.1f), Cover(std::abs(std::abs(p.y()) - 0.07f) - 0.02f, fp));
  return c;
}

}  // namespace

Rgb ObjectAlbedo(const ObjectAppearance& a, const Vec3f& p, const Vec3f& n, float fp) {
  switch (a.cls) {
    case ObjectClass::kCar:
      return CarAlbedo(a, p, n, fp);
    case ObjectClass::kBus:
      return BusAlbedo(a, p, n, fp);
    case ObjectClass::kMotorcycle:
      return MotorcycleAlbedo(a, p, n, fp);
    case ObjectClass::kPedestrian:
      return PedestrianAlbedo(a, p, n, fp);
  }
  return Grey(0.5f);
}

}  // namespace dspslam::sim
