// The sensor imperfections of the simulator (docs/simulator.md "Realism"), each measured against
// the same world without it: the LiDAR noise model, per-beam offsets and dark-surface dropouts,
// the written calibration's errors, dropped frames, time stamp jitter and the LiDAR clock offset,
// the rolling shutter and the vignetting; the realism levels, and determinism with all of them.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "geometry/se3.h"
#include "sim/presets.h"
#include "sim/sim_test_util.h"
#include "sim/simulator.h"
#include "testing/test_support.h"

namespace dspslam::sim {
namespace {

namespace fs = std::filesystem;

SimOptions Tiny(double duration_s = 1.0) {
  SimOptions o = MakePreset("tiny", 7);
  o.duration_s = duration_s;
  o.threads = 2;
  return o;
}

double Range(const lidar::LidarPoint& p) { return std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z); }

// The first scan of a world with `o`'s LiDAR options.
lidar::LidarScan FirstScan(const SimOptions& o) {
  Simulator sim(o);
  return sim.SimulateScan(0, nullptr);
}

TEST(Realism, LevelsSetEveryImperfectionAndLevelZeroIsTheIdealWorld) {
  SimOptions base = Tiny();
  SimOptions zero = base;
  SetSimOption(&zero, "realism", "0");
  EXPECT_EQ(FormatSimOptions(zero).substr(FormatSimOptions(zero).find("camera.type")),
            FormatSimOptions(base).substr(FormatSimOptions(base).find("camera.type")));
  SimOptions one = base, two = base;
  SetSimOption(&one, "realism", "1");
  SetSimOption(&two, "realism", "2");
  EXPECT_EQ(two.realism, 2);
  // Every magnitude grows from level to level.
  const std::vector<std::pair<std::string, std::function<double(const SimOptions&)>>> fields = {
      {"range_noise_per_100m", [](const SimOptions& o) { return o.lidar.range_noise_per_100m; }},
      {"incidence_noise", [](const SimOptions& o) { return o.lidar.incidence_noise; }},
      {"beam offset", [](const SimOptions& o) { return o.lidar.beam_elevation_error_deg; }},
      {"vignetting", [](const SimOptions& o) { return o.render.vignetting; }},
      {"rolling shutter", [](const SimOptions& o) { return o.render.rolling_shutter_s; }},
      {"motion blur", [](const SimOptions& o) { return o.render.exposure_time_s; }},
      {"mixed returns", [](const SimOptions& o) { return o.lidar.mixed_returns; }},
      {"auto exposure", [](const SimOptions& o) { return o.render.auto_exposure_step; }},
      {"fx fy", [](const SimOptions& o) { return o.errors.intrinsics_error; }},
      {"extrinsic rotation", [](const SimOptions& o) { return o.errors.extrinsic_rotation_deg; }},
      {"extrinsic translation",
       [](const SimOptions& o) { return o.errors.extrinsic_translation_m; }},
      {"LiDAR offset", [](const SimOptions& o) { return o.errors.lidar_time_offset_s; }},
      {"jitter", [](const SimOptions& o) { return o.errors.timestamp_jitter_s; }},
      {"frame drop", [](const SimOptions& o) { return o.errors.frame_drop; }}};
  for (const auto& [name, get] : fields) {
    EXPECT_EQ(get(zero), 0.0) << name;
    EXPECT_GT(get(one), 0.0) << name;
    EXPECT_GT(get(two), get(one)) << name;
  }
  // A darker-surface range that shrinks: the poor rig loses returns closer.
  EXPECT_LT(two.lidar.dark_range_m, one.lidar.dark_range_m);
  // Options set after the level override it.
  SetSimOption(&two, "lidar.dark_range_m", "0");
  EXPECT_EQ(two.lidar.dark_range_m, 0.0);
  EXPECT_THROW(SetSimOption(&two, "realism", "3"), core::InputError);
}

TEST(Realism, RangeNoiseGrowsWithRangeAsModelled) {
  SimOptions clean = Tiny();
  clean.lidar.range_noise = 0;
  clean.lidar.dropout = 0;
  clean.lidar.min_range = 0;  // no range cut: the same returns with and without noise
  clean.lidar.max_range = 2000;
  SimOptions noisy = clean;
  noisy.lidar.range_noise = 0.01;
  noisy.lidar.range_noise_per_100m = 0.2;  // σ = 0.01 + 0.002 r
  const lidar::LidarScan a = FirstScan(clean), b = FirstScan(noisy);
  ASSERT_EQ(a.points.size(), b.points.size());
  // σ of the range error in range bins, against the model at the bin's mean range.
  struct Bin {
    double lo, hi, sum2 = 0, sum_r = 0;
    int n = 0;
  };
  std::vector<Bin> bins = {{4, 12}, {25, 45}};
  for (size_t i = 0; i < a.points.size(); ++i) {
    const double r = Range(a.points[i]);
    for (Bin& bin : bins) {
      if (r < bin.lo || r >= bin.hi) continue;
      const double e = Range(b.points[i]) - r;
      bin.sum2 += e * e;
      bin.sum_r += r;
      ++bin.n;
    }
  }
  for (const Bin& bin : bins) {
    ASSERT_GT(bin.n, 500) << bin.lo;
    const double sigma = std::sqrt(bin.sum2 / bin.n);
    const double model = 0.01 + 0.002 * bin.sum_r / bin.n;
    EXPECT_NEAR(sigma, model, 0.1 * model) << "range " << bin.lo << "-" << bin.hi << " m";
  }
}

TEST(Realism, DarkFarAndGrazingSurfacesLoseTheirReturns) {
  SimOptions clean = Tiny();
  clean.lidar.dropout = 0;
  SimOptions dark = clean;
  dark.lidar.dark_range_m = 12.0;
  const lidar::LidarScan a = FirstScan(clean), b = FirstScan(dark);
  auto count = [](const lidar::LidarScan& s, double lo, double hi) {
    int n = 0;
    for (const auto& p : s.points) n += Range(p) >= lo && Range(p) < hi;
    return n;
  };
  const int near_a = count(a, 3, 8), near_b = count(b, 3, 8);
  const int far_a = count(a, 25, 200), far_b = count(b, 25, 200);
  ASSERT_GT(far_a, 1000);
  ASSERT_GT(near_a, 1000);
  EXPECT_GT(near_b, 0.8 * near_a) << "close surfaces return";
  EXPECT_LT(far_b, 0.2 * far_a) << "far surfaces (x < 1/4 at twice the dark range) do not";
}

TEST(Realism, BeamOffsetsFireOffTheNominalDirectionButWriteAlongIt) {
  SimOptions clean = Tiny();
  clean.lidar.range_noise = 0;
  clean.lidar.dropout = 0;
  SimOptions offset = clean;
  offset.lidar.beam_elevation_error_deg = 0.3;
  const lidar::LidarScan a = FirstScan(clean), b = FirstScan(offset);
  // Written elevations are the nominal beam elevations only.
  const int beams = clean.lidar.beams;
  std::set<int> nominal;
  for (int k = 0; k < beams; ++k) {
    const double el =
        clean.lidar.vertical_min_deg +
        (clean.lidar.vertical_max_deg - clean.lidar.vertical_min_deg) * k / (beams - 1);
    nominal.insert(static_cast<int>(std::lround(el * 100)));
  }
  int off_nominal = 0;
  for (const auto& p : b.points) {
    const double el = std::atan2(p.z, std::hypot(p.x, p.y)) * 180.0 / M_PI;
    off_nominal += !nominal.count(static_cast<int>(std::lround(el * 100)));
  }
  EXPECT_LT(off_nominal, static_cast<int>(b.points.size() / 1000));
  // Yet the ranges are those of other directions: on the road ahead the range of a beam that
  // looks 0.3° lower changes by about r / tan(elevation) · 0.3°, centimetres to decimetres.
  double mean_abs = 0;
  const size_t n = std::min(a.points.size(), b.points.size());
  for (size_t i = 0; i < n; ++i) mean_abs += std::abs(Range(a.points[i]) - Range(b.points[i]));
  EXPECT_GT(mean_abs / n, 0.02);
}

TEST(Realism, MixedReturnsAtDepthEdgesLieOnNeitherSurface) {
  SimOptions clean = Tiny();
  clean.lidar.range_noise = 0;
  clean.lidar.dropout = 0;
  auto changed = [&](double share, int* unlabelled) {
    SimOptions o = clean;
    o.lidar.mixed_returns = share;
    Simulator a(clean), b(o);
    std::vector<uint16_t> la, lb;
    const lidar::LidarScan sa = a.SimulateScan(0, &la), sb = b.SimulateScan(0, &lb);
    EXPECT_EQ(sa.points.size(), sb.points.size()) << "mixing moves returns, it drops none";
    int n = 0;
    *unlabelled = 0;
    for (size_t i = 0; i < sa.points.size(); ++i) {
      if (Range(sa.points[i]) == Range(sb.points[i])) continue;
      ++n;
      *unlabelled += lb[i] == 0;
    }
    return n;
  };
  int unlabelled_all = 0, unlabelled_half = 0;
  const int all = changed(1.0, &unlabelled_all), half = changed(0.5, &unlabelled_half);
  const int points = static_cast<int>(FirstScan(clean).points.size());
  EXPECT_GT(all, points / 200) << "edges are a few per cent of the returns";
  EXPECT_LT(all, points / 5);
  EXPECT_EQ(unlabelled_all, all) << "a mixed return belongs to no object";
  EXPECT_NEAR(half, 0.5 * all, 0.1 * all);
}

TEST(Realism, WrittenCalibrationIsOffByTheSetAmounts) {
  SimOptions o = Tiny();
  o.errors.intrinsics_error = 0.01;
  o.errors.principal_point_error_px = 3;
  o.errors.distortion_error = 0.02;
  o.errors.extrinsic_rotation_deg = 0.8;
  o.errors.extrinsic_translation_m = 0.06;
  const Simulator sim(o);
  const io::Settings s = sim.settings();
  EXPECT_NEAR(std::abs(s.camera.fx / o.camera.fx - 1.0), 0.01, 1e-12);
  EXPECT_NEAR(std::abs(s.camera.fy / o.camera.fy - 1.0), 0.01, 1e-12);
  EXPECT_NEAR(std::abs(s.camera.cx - o.camera.cx), 3.0, 1e-9);
  EXPECT_NEAR(std::abs(s.camera.distortion[0] - o.camera.distortion[0]), 0.02, 1e-12);
  ASSERT_TRUE(s.lidar.has_value());
  const geometry::SE3 err = s.lidar->T_cam_lidar * sim.T_cam_lidar().Inverse();
  EXPECT_NEAR(geometry::RotationAngle(err.rotation()) * 180.0 / M_PI, 0.8, 1e-9);
  EXPECT_NEAR(err.translation().norm(), 0.06, 1e-12);
  // The images are rendered with the true camera: only the written file is off.
  EXPECT_EQ(sim.camera()->options().fx, o.camera.fx);
}

TEST(Realism, DroppedFramesJitteredStampsAndTheLidarClockOffset) {
  SimOptions o = Tiny(2.0);
  o.errors.frame_drop = 0.2;
  o.errors.timestamp_jitter_s = 0.002;
  o.errors.lidar_time_offset_s = 0.02;
  Simulator sim(o);
  const SimOptions ideal_options = Tiny(2.0);
  const Simulator ideal(ideal_options);
  const auto& kept = sim.frame_times();
  const int all = static_cast<int>(ideal.frame_times().size());
  EXPECT_EQ(kept.front(), 0.0) << "the first frame is always there";
  const double share = static_cast<double>(kept.size()) / all;
  EXPECT_GT(share, 0.8 - 3 * std::sqrt(0.16 / all));
  EXPECT_LT(share, 0.8 + 3 * std::sqrt(0.16 / all));
  double sum2 = 0;
  for (size_t k = 0; k < kept.size(); ++k) {
    const double e = (sim.FrameStampNs(static_cast<int>(k)) - sim.TimeNs(kept[k])) * 1e-9;
    sum2 += e * e;
    EXPECT_LE(std::abs(e), 3 * 0.002 + 1e-9);
    if (k > 0) {
      EXPECT_GT(sim.FrameStampNs(static_cast<int>(k)), sim.FrameStampNs(static_cast<int>(k - 1)));
    }
  }
  const double sigma = std::sqrt(sum2 / kept.size());
  EXPECT_GT(sigma, 0.002 * 0.6);
  EXPECT_LT(sigma, 0.002 * 1.4);
  const lidar::LidarScan scan = sim.SimulateScan(1, nullptr);
  EXPECT_EQ(scan.t_ns - sim.TimeNs(sim.scan_times()[1]), 20'000'000);
}

// Grey images without pixel noise, so that two renders differ only by the option under test.
SimOptions NoiselessGrey() {
  SimOptions o = Tiny();
  o.render.noise_sigma = 0;
  o.render.color = false;
  return o;
}

// Mean |difference| per image row of two grey renders.
std::vector<double> RowDifference(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat ga, gb, d;
  a.convertTo(ga, CV_32F);
  b.convertTo(gb, CV_32F);
  cv::absdiff(ga, gb, d);
  std::vector<double> rows(static_cast<size_t>(d.rows));
  for (int y = 0; y < d.rows; ++y) rows[static_cast<size_t>(y)] = cv::mean(d.row(y))[0];
  return rows;
}

TEST(Realism, RollingShutterShearsTheImageAwayFromTheMiddleRow) {
  const SimOptions global = NoiselessGrey();
  SimOptions rolling = global;
  rolling.render.rolling_shutter_s = 0.06;
  Simulator a(global), b(rolling);
  const int k = 10;  // moving and turning
  const std::vector<double> rows = RowDifference(a.RenderFrame(k).image, b.RenderFrame(k).image);
  const int h = static_cast<int>(rows.size());
  double middle = 0, ends = 0;
  for (int y = h / 2 - 4; y < h / 2 + 4; ++y) middle += rows[static_cast<size_t>(y)];
  for (int y = 0; y < 8; ++y)
    ends += rows[static_cast<size_t>(y)] + rows[static_cast<size_t>(h - 1 - y)];
  middle /= 8;
  ends /= 16;
  EXPECT_GT(ends, 4 * middle + 0.5) << "rows read 30 ms before or after the middle move most";
}

// Mean absolute horizontal gradient over a column range of a grey image.
double Sharpness(const cv::Mat& grey, int x0, int x1) {
  double sum = 0;
  int n = 0;
  for (int y = 0; y < grey.rows; ++y) {
    for (int x = std::max(x0, 1); x < x1; ++x) {
      sum += std::abs(grey.at<uint8_t>(y, x) - grey.at<uint8_t>(y, x - 1));
      ++n;
    }
  }
  return sum / n;
}

TEST(Realism, MotionBlurSmearsTheSidesAndLeavesTheFocusOfExpansionSharp) {
  const SimOptions sharp = NoiselessGrey();
  SimOptions blurred = sharp;
  blurred.render.exposure_time_s = 0.05;
  Simulator a(sharp), b(blurred);
  const int k = 4;  // driving straight: the image expands from the middle
  const cv::Mat ia = a.RenderFrame(k).image, ib = b.RenderFrame(k).image;
  const int w = ia.cols;
  const double sides = (Sharpness(ib, 0, w / 6) + Sharpness(ib, w - w / 6, w)) /
                       (Sharpness(ia, 0, w / 6) + Sharpness(ia, w - w / 6, w));
  const double middle =
      Sharpness(ib, w / 2 - w / 12, w / 2 + w / 12) / Sharpness(ia, w / 2 - w / 12, w / 2 + w / 12);
  EXPECT_LT(sides, 0.85) << "the near sides move by several pixels in 50 ms";
  EXPECT_GT(middle, sides + 0.1);
  // Nothing is added or lost: the mean brightness stays.
  EXPECT_NEAR(cv::mean(ib)[0], cv::mean(ia)[0], 1.0);
}

TEST(Realism, VignettingDarkensTheCornersByTheSetShare) {
  const SimOptions plain = NoiselessGrey();
  SimOptions vignetted = plain;
  vignetted.render.vignetting = 0.5;
  Simulator a(plain), b(vignetted);
  const cv::Mat ia = a.RenderFrame(0).image, ib = b.RenderFrame(0).image;
  const int w = ia.cols, h = ia.rows;
  const cv::Rect centre(w / 2 - 8, h / 2 - 8, 16, 16);
  // The bottom corners (road; the top ones may be sky, which is lit the same and saturates less).
  const cv::Rect corner_l(0, h - 6, 6, 6), corner_r(w - 6, h - 6, 6, 6);
  const double c = cv::mean(ib(centre))[0] / cv::mean(ia(centre))[0];
  const double e = (cv::mean(ib(corner_l))[0] + cv::mean(ib(corner_r))[0]) /
                   (cv::mean(ia(corner_l))[0] + cv::mean(ia(corner_r))[0]);
  EXPECT_NEAR(c, 1.0, 0.02);
  EXPECT_NEAR(e, 0.5, 0.06) << "1 - 0.5 (r/r_corner)^2 at the corners";
}

TEST(Realism, PoorRigIsStillTheSameBytesWhateverTheThreadCount) {
  testing::TempDir dir;
  SimOptions o = Tiny();
  ApplyRealism(&o, 2);
  o.lidar.mixed_returns = 0.3;
  o.threads = 1;
  Simulator(o).Run(dir / "one");
  o.threads = 3;
  Simulator(o).Run(dir / "three");
  const auto a = AllFiles(dir / "one"), b = AllFiles(dir / "three");
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, bytes] : a) EXPECT_TRUE(b.count(name) && b.at(name) == bytes) << name;
}

}  // namespace
}  // namespace dspslam::sim
