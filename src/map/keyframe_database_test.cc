#include "map/keyframe_database.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "features/features_test_util.h"
#include "features/orb_extractor.h"

namespace dspslam::map {
namespace {

using features::BowVector;
using features::Vocabulary;
using features::WordId;
using ::testing::HasSubstr;

KeyframeQueryOptions Top(int n) {
  KeyframeQueryOptions o;
  o.max_results = n;
  return o;
}

// ---- options and bookkeeping on hand-made vectors -------------------------------------------

TEST(KeyframeQueryOptions, DefaultsPassAndBadValuesNameTheField) {
  EXPECT_NO_THROW(KeyframeQueryOptions{}.Check());
  auto message = [](auto edit) {
    KeyframeQueryOptions o;
    edit(o);
    try {
      o.Check();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_THAT(message([](auto& o) { o.max_results = 0; }), HasSubstr("max_results"));
  EXPECT_THAT(message([](auto& o) { o.min_score = 1.5; }), HasSubstr("min_score"));
  EXPECT_THAT(message([](auto& o) { o.min_ratio_to_best = -0.1; }), HasSubstr("min_ratio_to_best"));
  EXPECT_THAT(message([](auto& o) { o.min_shared_words = 0; }), HasSubstr("min_shared_words"));
}

TEST(KeyframeDatabase, AddRejectsNoIdAndUnsortedVectors) {
  KeyframeDatabase db;
  EXPECT_THROW(db.Add(kNoId, {{1, 1.0}}), std::invalid_argument);
  EXPECT_THROW(db.Add(3, {{2, 0.5}, {1, 0.5}}), std::invalid_argument);
  EXPECT_THROW(db.Add(3, {{1, 0.5}, {1, 0.5}}), std::invalid_argument);
  EXPECT_EQ(db.size(), 0);
}

TEST(KeyframeDatabase, ScoresAreTheL1ScoreBestFirstTiesByIdAndFiltered) {
  KeyframeDatabase db;
  const BowVector a{{1, 0.5}, {2, 0.3}, {7, 0.2}};
  const BowVector b{{2, 0.6}, {3, 0.1}, {7, 0.3}};
  const BowVector c{{1, 0.1}, {9, 0.9}};
  const BowVector far{{20, 1.0}};
  db.Add(4, b);
  db.Add(2, b);  // the same vector as 4: tie, lower id first
  db.Add(7, c);
  db.Add(9, far);
  db.Add(1, a);
  EXPECT_EQ(db.size(), 5);

  const std::vector<KeyframeCandidate> all = db.Query(a, {});
  ASSERT_EQ(all.size(), 4u);  // 9 shares no word
  EXPECT_EQ(all[0], (KeyframeCandidate{1, Vocabulary::Score(a, a), 3}));
  EXPECT_EQ(all[1], (KeyframeCandidate{2, Vocabulary::Score(a, b), 2}));
  EXPECT_EQ(all[2], (KeyframeCandidate{4, Vocabulary::Score(a, b), 2}));
  EXPECT_EQ(all[3], (KeyframeCandidate{7, Vocabulary::Score(a, c), 1}));
  EXPECT_NEAR(all[1].score, 0.5, 1e-12);

  KeyframeQueryOptions o;
  o.exclude = {1};
  o.max_results = 1;
  EXPECT_EQ(db.Query(a, o), (std::vector<KeyframeCandidate>{all[1]}));
  o = {};
  o.min_score = 0.2;
  EXPECT_EQ(db.Query(a, o).size(), 3u);
  o = {};
  o.min_ratio_to_best = 0.6;  // 0.6 × 1.0: only the query itself
  EXPECT_EQ(db.Query(a, o).size(), 1u);
  o = {};
  o.min_shared_words = 2;
  EXPECT_EQ(db.Query(a, o).size(), 3u);
  EXPECT_TRUE(db.Query({}, {}).empty());
  EXPECT_EQ(db.KeyframesWithWord(2), 3);
  EXPECT_EQ(db.Get(7), c);
  EXPECT_FALSE(db.Get(8).has_value());
}

TEST(KeyframeDatabase, EraseAndReplaceUpdateTheInvertedIndex) {
  KeyframeDatabase db;
  db.Add(1, {{1, 0.5}, {2, 0.5}});
  db.Add(2, {{2, 0.5}, {3, 0.5}});
  db.Erase(1);
  db.Erase(42);  // absent: no-op
  EXPECT_FALSE(db.Contains(1));
  EXPECT_EQ(db.KeyframesWithWord(1), 0);
  EXPECT_EQ(db.KeyframesWithWord(2), 1);
  EXPECT_TRUE(db.Query({{1, 1.0}}, {}).empty());
  // Re-adding replaces the old words instead of adding to them.
  db.Add(2, {{5, 1.0}});
  EXPECT_EQ(db.KeyframesWithWord(2), 0);
  EXPECT_EQ(db.Query({{5, 1.0}}, {}), (std::vector<KeyframeCandidate>{{2, 1.0, 1}}));
  db.Clear();
  EXPECT_EQ(db.size(), 0);
  EXPECT_EQ(db.KeyframesWithWord(5), 0);
}

TEST(KeyframeDatabase, ConcurrentAddEraseAndQueryStayConsistent) {
  KeyframeDatabase db;
  auto bow = [](KeyframeId id) {
    return BowVector{{WordId(id % 7), 0.5}, {WordId(100 + id % 13), 0.5}};
  };
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (KeyframeId id = 1; id <= 2000; ++id) {
      db.Add(id, bow(id));
      if (id % 3 == 0) db.Erase(id - 1);
    }
    done = true;
  });
  int queries = 0;
  do {
    for (const KeyframeCandidate& c : db.Query(bow(5), {})) {
      ASSERT_GT(c.score, 0.0);
      ASSERT_LE(c.score, 1.0);
    }
    ++queries;
  } while (!done);
  writer.join();
  EXPECT_GT(queries, 0);
  // Keyframes 2, 5, ..., 1997 (id ≡ 2 mod 3, below 2000) were erased; the rest remain.
  EXPECT_EQ(db.size(), 2000 - 666);
  for (const KeyframeCandidate& c : db.Query(bow(5), Top(2000))) {
    EXPECT_TRUE(c.id % 3 != 2 || c.id == 2000) << c.id;
  }
}

// ---- a simulated drive ----------------------------------------------------------------------

constexpr int kCropWidth = 640;
constexpr int kCropHeight = 480;
constexpr int kStep = 320;  // px between keyframes: neighbours overlap by half
constexpr int kKeyframes = 16;

cv::Mat Descriptors(const cv::Mat& image) {
  static const features::OrbExtractor extractor = [] {
    features::OrbOptions o;
    o.num_features = 1000;
    return features::OrbExtractor(o);
  }();
  return extractor.Extract(image).descriptors;
}

// The drive's place j seen again: a little further along, turned, with sensor noise.
cv::Mat Revisit(const cv::Mat& world, int j, uint64_t seed) {
  const cv::Mat crop = world(cv::Rect(j * kStep + 24, 6, kCropWidth, kCropHeight)).clone();
  cv::Mat warped;
  cv::warpAffine(crop, warped, features::test::RotationShift(crop.size(), -3.0, 0.0, 0.0),
                 crop.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  cv::Mat noise(crop.size(), CV_32F);
  cv::RNG(seed).fill(noise, cv::RNG::NORMAL, 0.0, 4.0);
  cv::Mat f;
  warped.convertTo(f, CV_32F);
  f += noise;
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

class DriveTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // Trained on other textures than the drive's, as a shipped vocabulary would be.
    std::vector<cv::Mat> training;
    for (uint64_t seed = 100; seed < 124; ++seed) {
      training.push_back(Descriptors(features::test::TexturedImage(kCropWidth, kCropHeight, seed)));
    }
    voc_ = std::make_unique<Vocabulary>(Vocabulary::Train(training, {}));
    world_ = std::make_unique<cv::Mat>(features::test::TexturedImage(
        kStep * (kKeyframes - 1) + kCropWidth + 32, kCropHeight + 12, 11));
  }
  static void TearDownTestSuite() {
    voc_.reset();
    world_.reset();
  }

  static BowVector KeyframeBow(int j) {
    return voc_->Transform(Descriptors((*world_)(cv::Rect(j * kStep, 0, kCropWidth, kCropHeight))));
  }
  static BowVector RevisitBow(int j) {
    return voc_->Transform(Descriptors(Revisit(*world_, j, j)));
  }
  // Keyframe j has id j + 1 (ids start at 1).
  static KeyframeId IdOf(int j) { return KeyframeId(j + 1); }

  void BuildDatabase() {
    for (int j = 0; j < kKeyframes; ++j) db_.Add(IdOf(j), KeyframeBow(j));
  }

  KeyframeDatabase db_;
  static std::unique_ptr<Vocabulary> voc_;
  static std::unique_ptr<cv::Mat> world_;
};
std::unique_ptr<Vocabulary> DriveTest::voc_;
std::unique_ptr<cv::Mat> DriveTest::world_;

TEST_F(DriveTest, RevisitedPlaceRanksFirst) {
  BuildDatabase();
  ASSERT_EQ(db_.size(), kKeyframes);
  int rank1 = 0, queries = 0;
  double min_margin = 1.0;
  for (int j = 0; j < kKeyframes; ++j) {
    const std::vector<KeyframeCandidate> c = db_.Query(RevisitBow(j), Top(3));
    ASSERT_GE(c.size(), 2u);
    ++queries;
    rank1 += c[0].id == IdOf(j);
    EXPECT_EQ(c[0].id, IdOf(j)) << "revisit of keyframe " << j << ": best " << c[0].id;
    min_margin = std::min(min_margin, c[0].score - c[1].score);
    // Only places overlapping the revisit (neighbours of j) follow it.
    EXPECT_LE(std::abs(int(c[1].id) - int(IdOf(j))), 2) << "keyframe " << j;
  }
  RecordProperty("rank1", std::to_string(rank1) + "/" + std::to_string(queries));
  RecordProperty("min_margin", std::to_string(min_margin));
  EXPECT_EQ(rank1, queries);
}

TEST_F(DriveTest, ErasedKeyframesNeverComeBack) {
  BuildDatabase();
  const std::vector<int> erased{4, 5, 9, 13};
  for (int j : erased) db_.Erase(IdOf(j));
  EXPECT_EQ(db_.size(), kKeyframes - int(erased.size()));
  for (int j : erased) {
    const std::vector<KeyframeCandidate> c = db_.Query(RevisitBow(j), Top(kKeyframes));
    ASSERT_FALSE(c.empty());
    for (const KeyframeCandidate& k : c) {
      for (int e : erased) EXPECT_NE(k.id, IdOf(e)) << "erased keyframe " << e << " returned";
    }
    // The place is still found through a neighbour.
    EXPECT_LE(std::abs(int(c[0].id) - int(IdOf(j))), 2) << "keyframe " << j;
  }
  // Excluding keyframes works the same way, e.g. the query's own covisible neighbours.
  KeyframeQueryOptions o;
  o.exclude = {IdOf(9), IdOf(10), IdOf(11)};
  const std::vector<KeyframeCandidate> c = db_.Query(RevisitBow(10), o);
  for (const KeyframeCandidate& k : c) EXPECT_FALSE(o.exclude.contains(k.id));
}

}  // namespace
}  // namespace dspslam::map
