#include "features/vocabulary.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>  // snprintf
#include <fstream>
#include <iterator>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "features/features_test_util.h"
#include "features/orb_extractor.h"

namespace dspslam::features {
namespace {

using ::testing::HasSubstr;

constexpr int kWidth = 640;
constexpr int kHeight = 480;

OrbExtractor MakeExtractor(int num_features = 1000) {
  OrbOptions o;
  o.num_features = num_features;
  return OrbExtractor(o);
}

cv::Mat Descriptors(const cv::Mat& image) {
  static const OrbExtractor extractor = MakeExtractor();
  return extractor.Extract(image).descriptors;
}

// The same place seen again: turned, shifted, and with sensor noise.
cv::Mat Revisit(const cv::Mat& image, uint64_t seed) {
  cv::Mat warped;
  cv::warpAffine(image, warped, test::RotationShift(image.size(), 4.0, 12.0, -7.0), image.size(),
                 cv::INTER_LINEAR, cv::BORDER_REFLECT);
  cv::Mat noise(image.size(), CV_32F);
  cv::RNG(seed).fill(noise, cv::RNG::NORMAL, 0.0, 4.0);
  cv::Mat f;
  warped.convertTo(f, CV_32F);
  f += noise;
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

std::vector<cv::Mat> TrainingDescriptors() {
  std::vector<cv::Mat> d;
  for (uint64_t seed = 100; seed < 124; ++seed) {
    d.push_back(Descriptors(test::TexturedImage(kWidth, kHeight, seed)));
  }
  return d;
}

// The defaults (10^4 words), on 24 images × 1000 features.
VocabularyOptions SmallOptions() { return VocabularyOptions{}; }

// Trained once for the suite (a second or two); tests only read it.
class VocabularyTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    training_ = std::make_unique<std::vector<cv::Mat>>(TrainingDescriptors());
    voc_ = std::make_unique<Vocabulary>(Vocabulary::Train(*training_, SmallOptions()));
  }
  static void TearDownTestSuite() {
    voc_.reset();
    training_.reset();
  }
  static const Vocabulary& voc() { return *voc_; }
  static const std::vector<cv::Mat>& training() { return *training_; }

 private:
  static std::unique_ptr<std::vector<cv::Mat>> training_;
  static std::unique_ptr<Vocabulary> voc_;
};
std::unique_ptr<std::vector<cv::Mat>> VocabularyTest::training_;
std::unique_ptr<Vocabulary> VocabularyTest::voc_;

std::string ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void WriteBytes(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string LoadError(const std::filesystem::path& path) {
  try {
    Vocabulary::Load(path);
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "(loaded)";
}

// ---- options and input ----------------------------------------------------------------------

TEST(VocabularyOptions, DefaultsPassAndBadValuesNameTheField) {
  EXPECT_NO_THROW(VocabularyOptions{}.Check());
  auto message = [](auto edit) {
    VocabularyOptions o;
    edit(o);
    try {
      o.Check();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_THAT(message([](auto& o) { o.branching = 1; }), HasSubstr("branching"));
  EXPECT_THAT(message([](auto& o) { o.branching = 256; }), HasSubstr("branching"));
  EXPECT_THAT(message([](auto& o) { o.depth = 0; }), HasSubstr("depth"));
  EXPECT_THAT(message([](auto& o) { o.max_iterations = 0; }), HasSubstr("max_iterations"));
  EXPECT_THAT(message([](auto& o) { o.depth = 10; }), HasSubstr("2^24"));
}

TEST(VocabularyTrain, RejectsBadInput) {
  EXPECT_THROW(Vocabulary::Train({}, VocabularyOptions{}), std::invalid_argument);
  EXPECT_THROW(Vocabulary::Train({cv::Mat()}, VocabularyOptions{}), std::invalid_argument);
  EXPECT_THROW(Vocabulary::Train({cv::Mat(5, 16, CV_8U, cv::Scalar(0))}, VocabularyOptions{}),
               std::invalid_argument);
  EXPECT_THROW(Vocabulary::Train({cv::Mat(5, 32, CV_32F, cv::Scalar(0))}, VocabularyOptions{}),
               std::invalid_argument);
  VocabularyOptions bad;
  bad.branching = 0;
  EXPECT_THROW(Vocabulary::Train({cv::Mat(5, 32, CV_8U, cv::Scalar(0))}, bad),
               std::invalid_argument);
}

TEST(VocabularyTrain, IdenticalDescriptorsGiveOneWord) {
  const Vocabulary voc = Vocabulary::Train({cv::Mat(20, 32, CV_8U, cv::Scalar(0x5a))}, {});
  EXPECT_EQ(voc.num_words(), 1);
  EXPECT_EQ(voc.max_level(), 1);
  // One image with the word: log(1 / 1) = 0, so no word carries information.
  EXPECT_TRUE(voc.Transform(cv::Mat(3, 32, CV_8U, cv::Scalar(0x5a))).empty());
}

// ---- the tree -------------------------------------------------------------------------------

TEST_F(VocabularyTest, TreeIsWellFormed) {
  const VocabularyOptions o = SmallOptions();
  EXPECT_EQ(voc().num_training_images(), 24);
  EXPECT_EQ(voc().max_level(), o.depth);
  // 24 000 descriptors fill most of the 10⁴ leaves.
  EXPECT_GT(voc().num_words(), 7000);
  EXPECT_LE(voc().num_words(), 10000);
  EXPECT_LE(voc().num_nodes(), 1 + 10 + 100 + 1000 + 10000);
  int positive = 0;
  for (int w = 0; w < voc().num_words(); ++w) {
    EXPECT_GE(voc().Weight(w), 0.0);
    EXPECT_LE(voc().Weight(w), std::log(24.0) + 1e-12);
    positive += voc().Weight(w) > 0.0;
  }
  EXPECT_GT(positive, voc().num_words() / 2);
  for (int n = 1; n < voc().num_nodes(); ++n) EXPECT_GE(voc().LevelOf(n), 1);
}

TEST_F(VocabularyTest, TransformIsSortedNormalisedAndGroupsEveryFeature) {
  const cv::Mat d = Descriptors(test::TexturedImage(kWidth, kHeight, 300));
  ASSERT_GT(d.rows, 500);
  FeatureVector fv;
  const BowVector bow = voc().Transform(d, &fv, 1);
  ASSERT_FALSE(bow.empty());
  double sum = 0.0;
  for (size_t i = 0; i < bow.size(); ++i) {
    if (i > 0) {
      EXPECT_LT(bow[i - 1].first, bow[i].first);
    }
    EXPECT_GT(bow[i].second, 0.0);
    EXPECT_LT(bow[i].first, WordId(voc().num_words()));
    sum += bow[i].second;
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
  // Each row sits under exactly one node, on level depth − 1, and shares that node with the
  // word Transform gave it.
  std::vector<int> seen(d.rows, 0);
  for (const auto& [node, rows] : fv) {
    EXPECT_EQ(voc().LevelOf(node), voc().max_level() - 1);
    EXPECT_TRUE(std::is_sorted(rows.begin(), rows.end()));
    for (int r : rows) ++seen[r];
  }
  EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](int n) { return n == 1; }));
  // Level 0 from the root: one node holds everything.
  FeatureVector root;
  voc().Transform(d, &root, 10);
  ASSERT_EQ(root.size(), 1u);
  EXPECT_EQ(root.begin()->first, 0u);
  EXPECT_EQ(static_cast<int>(root.begin()->second.size()), d.rows);
  // No features: an empty vector, not an error.
  EXPECT_TRUE(voc().Transform(cv::Mat()).empty());
  EXPECT_THROW(voc().Transform(cv::Mat(3, 31, CV_8U)), std::invalid_argument);
}

// ---- scores ---------------------------------------------------------------------------------

TEST(VocabularyScore, IsTheL1Score) {
  const BowVector a{{1, 0.5}, {2, 0.3}, {7, 0.2}};
  const BowVector b{{2, 0.6}, {3, 0.1}, {7, 0.3}};
  // 1 − ½(0.5 + 0.3 + 0.1 + 0.1) = 0.5
  EXPECT_NEAR(Vocabulary::Score(a, b), 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(Vocabulary::Score(a, b), Vocabulary::Score(b, a));
  EXPECT_NEAR(Vocabulary::Score(a, a), 1.0, 1e-12);
  EXPECT_EQ(Vocabulary::Score(a, {{4, 1.0}}), 0.0);
  EXPECT_EQ(Vocabulary::Score(a, {}), 0.0);
}

TEST_F(VocabularyTest, SamePlaceScoresFarAboveOtherPlaces) {
  // Places the vocabulary was not trained on, each seen twice.
  std::vector<BowVector> places, revisits;
  for (uint64_t seed = 200; seed < 206; ++seed) {
    const cv::Mat image = test::TexturedImage(kWidth, kHeight, seed);
    places.push_back(voc().Transform(Descriptors(image)));
    revisits.push_back(voc().Transform(Descriptors(Revisit(image, seed))));
  }
  const size_t n = places.size();
  double min_same = 1.0, max_other = 0.0, sum_same = 0.0, sum_other = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double same = Vocabulary::Score(places[i], revisits[i]);
    min_same = std::min(min_same, same);
    sum_same += same;
    for (size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      const double other = Vocabulary::Score(places[i], revisits[j]);
      max_other = std::max(max_other, other);
      sum_other += other;
      EXPECT_LT(Vocabulary::Score(places[i], places[j]), 0.25) << "places " << i << ", " << j;
    }
  }
  const double mean_same = sum_same / n, mean_other = sum_other / (n * (n - 1));
  RecordProperty("mean_same_place_score", std::to_string(mean_same));
  RecordProperty("mean_other_place_score", std::to_string(mean_other));
  // Measured: same place 0.24 … 0.30 (mean 0.27), other places 0.14 … 0.18 (mean 0.16). Only
  // ~45 % of the keypoints are re-detected after the warp and a third of those keep their word
  // at 10⁴ words; all that the score needs is that every revisit beats every other place.
  EXPECT_GT(min_same, 1.2 * max_other) << "same ≥ " << min_same << ", other ≤ " << max_other;
  EXPECT_GT(mean_same, 1.5 * mean_other) << "mean same " << mean_same << ", other " << mean_other;
  // The same image: every word shared.
  EXPECT_NEAR(Vocabulary::Score(places[0], places[0]), 1.0, 1e-12);
}

// ---- determinism and files ------------------------------------------------------------------

TEST_F(VocabularyTest, TrainingIsDeterministic) {
  const Vocabulary again = Vocabulary::Train(training(), SmallOptions());
  EXPECT_EQ(again.ToBytes(), voc().ToBytes());
  VocabularyOptions other = SmallOptions();
  other.seed = 1;
  EXPECT_NE(Vocabulary::Train(training(), other).ToBytes(), voc().ToBytes());
}

TEST_F(VocabularyTest, SaveLoadRoundTripIsExact) {
  const dspslam::testing::TempDir dir;
  const auto path = dir / "voc.dbow";
  voc().Save(path);
  const Vocabulary loaded = Vocabulary::Load(path);
  EXPECT_EQ(loaded.num_words(), voc().num_words());
  EXPECT_EQ(loaded.num_nodes(), voc().num_nodes());
  EXPECT_EQ(loaded.num_training_images(), voc().num_training_images());
  EXPECT_EQ(loaded.options().seed, voc().options().seed);
  for (uint64_t seed : {300, 301}) {
    const cv::Mat d = Descriptors(test::TexturedImage(kWidth, kHeight, seed));
    FeatureVector fa, fb;
    EXPECT_EQ(voc().Transform(d, &fa), loaded.Transform(d, &fb));
    EXPECT_EQ(fa, fb);
  }
  const auto again = dir / "again.dbow";
  loaded.Save(again);
  EXPECT_EQ(ReadBytes(again), ReadBytes(path));
  EXPECT_EQ(loaded.ToBytes(), ReadBytes(path));
}

TEST_F(VocabularyTest, LoadRefusesBrokenFilesWithTheReason) {
  const dspslam::testing::TempDir dir;
  const std::string good = voc().ToBytes();
  const auto path = dir / "broken.dbow";

  EXPECT_THAT(LoadError(dir / "missing.dbow"),
              HasSubstr("missing.dbow: vocabulary file not found"));

  std::string bytes = good;
  bytes[1] = 'X';
  WriteBytes(path, bytes);
  EXPECT_THAT(LoadError(path), HasSubstr("broken.dbow: magic: not a vocabulary file"));

  bytes = good;
  bytes[8] = 2;  // version (u32 little-endian after the 8 magic bytes)
  WriteBytes(path, bytes);
  EXPECT_THAT(LoadError(path), HasSubstr("unsupported format version 2"));

  WriteBytes(path, good.substr(0, good.size() - 100));
  EXPECT_THAT(LoadError(path), HasSubstr("truncated file"));
  WriteBytes(path, good.substr(0, 10));
  EXPECT_THAT(LoadError(path), HasSubstr("truncated file"));

  bytes = good;
  bytes[good.size() / 2] ^= 0x10;
  WriteBytes(path, bytes);
  EXPECT_THAT(LoadError(path), HasSubstr("checksum: mismatch"));

  WriteBytes(path, good + "x");
  EXPECT_THAT(LoadError(path), HasSubstr("unexpected bytes after the end"));

  WriteBytes(path, good);
  EXPECT_NO_THROW(Vocabulary::Load(path));
}

// ---- the shipped vocabulary -----------------------------------------------------------------

std::filesystem::path ShippedPath() {
  return dspslam::testing::SourceDir() / "models" / "orb_vocabulary.dbow";
}

TEST(ShippedVocabulary, LoadsWithTheDefaultOptions) {
  const Vocabulary voc = Vocabulary::Load(ShippedPath());
  EXPECT_EQ(voc.options().branching, VocabularyOptions{}.branching);
  EXPECT_EQ(voc.options().depth, VocabularyOptions{}.depth);
  EXPECT_EQ(voc.max_level(), VocabularyOptions{}.depth);
  EXPECT_GT(voc.num_words(), 9000);
  EXPECT_LT(std::filesystem::file_size(ShippedPath()), 2u << 20);
  // Re-saving gives the shipped bytes (it is a file this code writes).
  EXPECT_EQ(voc.ToBytes(), ReadBytes(ShippedPath()));
}

// Same place (turned, shifted, noised) against other places, on images it was not trained on.
TEST(ShippedVocabulary, RevisitsBeatOtherPlacesOnSyntheticTexture) {
  const Vocabulary voc = Vocabulary::Load(ShippedPath());
  const OrbExtractor extractor{OrbOptions{}};  // the settings it was trained with
  std::vector<BowVector> places, revisits;
  for (uint64_t seed = 500; seed < 504; ++seed) {
    const cv::Mat image = test::TexturedImage(test::kKittiWidth, test::kKittiHeight, seed);
    places.push_back(voc.Transform(extractor.Extract(image).descriptors));
    revisits.push_back(voc.Transform(extractor.Extract(Revisit(image, seed)).descriptors));
  }
  for (size_t i = 0; i < places.size(); ++i) {
    const double same = Vocabulary::Score(places[i], revisits[i]);
    for (size_t j = 0; j < places.size(); ++j) {
      if (j == i) continue;
      EXPECT_GT(same, 1.2 * Vocabulary::Score(places[i], revisits[j])) << i << ", " << j;
    }
  }
}

// KITTI frames (in the training set): a frame and its perturbed copy against frames further on.
TEST(ShippedVocabulary, KittiRevisitBeatsLaterFrames) {
  DSPSLAM_SHARED_DATA_OR_SKIP(seq, test::kKittiSequence);
  const Vocabulary voc = Vocabulary::Load(ShippedPath());
  const OrbExtractor extractor{OrbOptions{}};
  auto frame = [&](int index) {
    char name[32];
    std::snprintf(name, sizeof(name), "%010d.png", index);
    const cv::Mat image =
        cv::imread((seq / "image_02" / "data" / name).string(), cv::IMREAD_GRAYSCALE);
    EXPECT_FALSE(image.empty()) << name;
    return image;
  };
  for (int index : {0, 40}) {
    const cv::Mat image = frame(index);
    const BowVector place = voc.Transform(extractor.Extract(image).descriptors);
    const BowVector revisit = voc.Transform(extractor.Extract(Revisit(image, 3)).descriptors);
    const double same = Vocabulary::Score(place, revisit);
    const int later = index + 37;
    const double other =
        Vocabulary::Score(place, voc.Transform(extractor.Extract(frame(later)).descriptors));
    RecordProperty("kitti_" + std::to_string(index),
                   std::to_string(same) + " vs " + std::to_string(other));
    EXPECT_GT(same, other) << "frame " << index << " vs " << later;
  }
}

}  // namespace
}  // namespace dspslam::features
