#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "core/files.h"
#include "core/timing.h"
#include "testing/test_support.h"

namespace dspslam::core {
namespace {

TEST(Summarize, MatchesHandComputedStatistics) {
  const Summary s = Summarize({1, 2, 3, 4, 10});
  EXPECT_EQ(s.count, 5u);
  EXPECT_DOUBLE_EQ(s.mean, 4.0);
  EXPECT_DOUBLE_EQ(s.median, 3.0);
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(s.max, 10.0);
  EXPECT_NEAR(s.rmse, std::sqrt(130.0 / 5.0), 1e-12);
  EXPECT_NEAR(s.stddev, std::sqrt(130.0 / 5.0 - 16.0), 1e-12);
  // p95 interpolates between the 4th (4) and 5th (10) order statistics at 0.8 of the way.
  EXPECT_NEAR(s.p95, 4.0 + 0.8 * 6.0, 1e-12);
  EXPECT_EQ(Summarize({}).count, 0u);
}

TEST(WriteFileAtomically, WritesCompleteFile) {
  testing::TempDir dir;
  const auto path = dir / "sub" / "out.txt";
  WriteFileAtomically(path, [](std::ostream& out) { out << "hello\n"; });
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), "hello\n");
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".partial"));
}

TEST(WriteFileAtomically, FailureLeavesPreviousContentAndNoTemporary) {
  testing::TempDir dir;
  const auto path = dir / "out.txt";
  WriteFileAtomically(path, [](std::ostream& out) { out << "old"; });
  EXPECT_THROW(WriteFileAtomically(path,
                                   [](std::ostream& out) {
                                     out << "half";
                                     throw InputError("boom");
                                   }),
               InputError);
  std::ifstream in(path);
  std::string content;
  in >> content;
  EXPECT_EQ(content, "old");
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".partial"));
}

std::string Slurp(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A new result replaces the old one as a whole: no file of the old run is left.
TEST(ResultFolder, CommitReplacesThePreviousResultWhole) {
  testing::TempDir dir;
  const auto out = dir / "run";
  WriteFileAtomically(out / "old_only.txt", [](std::ostream& o) { o << "old"; });
  WriteFileAtomically(out / "both.txt", [](std::ostream& o) { o << "old"; });
  {
    ResultFolder result(out);
    EXPECT_EQ(result.path(), dir / "run.partial");
    WriteFileAtomically(result.path() / "both.txt", [](std::ostream& o) { o << "new"; });
    EXPECT_EQ(Slurp(out / "both.txt"), "old");  // untouched until the commit
    result.Commit();
  }
  EXPECT_EQ(Slurp(out / "both.txt"), "new");
  EXPECT_FALSE(std::filesystem::exists(out / "old_only.txt"));
  EXPECT_FALSE(std::filesystem::exists(dir / "run.partial"));
  // Into a folder that did not exist, with a trailing slash.
  ResultFolder fresh((dir / "fresh").string() + "/");
  WriteFileAtomically(fresh.path() / "a.txt", [](std::ostream& o) { o << "a"; });
  fresh.Commit();
  EXPECT_EQ(Slurp(dir / "fresh" / "a.txt"), "a");
}

// A run that fails (or is killed: its stale partial folder) leaves the previous result.
TEST(ResultFolder, FailureLeavesThePreviousResultAndBadFoldersFailAtOnce) {
  testing::TempDir dir;
  const auto out = dir / "run";
  WriteFileAtomically(out / "result.txt", [](std::ostream& o) { o << "old"; });
  WriteFileAtomically(dir / "run.partial" / "stale.txt", [](std::ostream& o) { o << "killed"; });
  {
    ResultFolder result(out);
    EXPECT_FALSE(std::filesystem::exists(result.path() / "stale.txt"));
    WriteFileAtomically(result.path() / "result.txt", [](std::ostream& o) { o << "half"; });
  }  // no Commit: an exception ended the run
  EXPECT_EQ(Slurp(out / "result.txt"), "old");
  EXPECT_FALSE(std::filesystem::exists(dir / "run.partial"));

  WriteFileAtomically(dir / "file", [](std::ostream& o) { o << "x"; });
  try {
    ResultFolder bad(dir / "file");
    FAIL() << "a file accepted as the result folder";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is a file"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ResultFolder(dir / "file" / "under"), InputError);
}

TEST(ThrowInputError, NamesWhereAndWhat) {
  try {
    ThrowInputError("calib.txt:3", "expected 12 numbers");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "calib.txt:3: expected 12 numbers");
  }
}

}  // namespace
}  // namespace dspslam::core
