// `dspslam train-vocabulary`: trains the bag-of-binary-words vocabulary of place recognition
// (features/vocabulary.h) on the ORB features of a set of images and writes a vocabulary file
// (docs/vocabulary_format.md). Same images and arguments → byte-identical file.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "cli_checks.h"
#include "commands.h"
#include "core/error.h"
#include "core/timing.h"
#include "features/orb_extractor.h"
#include "features/vocabulary.h"

namespace dspslam::cli {
namespace {

namespace fs = std::filesystem;

struct TrainVocabularyArgs {
  std::vector<std::string> images;
  std::string out;
  features::VocabularyOptions vocabulary;
  features::OrbOptions orb;
  int max_images = 0;
};

bool IsImageFile(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

// Image files directly in `dir`, sorted by name.
std::vector<fs::path> ImagesIn(const fs::path& dir) {
  std::vector<fs::path> found;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && IsImageFile(e.path())) found.push_back(e.path());
  }
  std::sort(found.begin(), found.end());
  return found;
}

// A file, or a folder of images: its own, else those of the image folder of a sequence
// (generic sequence: camera0/images, KITTI raw: image_02/data, or plain images/).
std::vector<fs::path> ImagesOf(const std::string& input) {
  const fs::path path(input);
  std::error_code ec;
  if (!fs::exists(path, ec)) core::ThrowInputError(input, "no such file or folder (--images)");
  if (!fs::is_directory(path, ec)) {
    if (!IsImageFile(path)) core::ThrowInputError(input, "not a .png/.jpg image (--images)");
    return {path};
  }
  std::vector<fs::path> found = ImagesIn(path);
  for (const char* sub : {"images", "camera0/images", "image_02/data"}) {
    if (!found.empty()) break;
    if (fs::is_directory(path / sub, ec)) found = ImagesIn(path / sub);
  }
  if (found.empty()) {
    core::ThrowInputError(input,
                          "no .png/.jpg images in the folder, nor in its images/, "
                          "camera0/images/ or image_02/data/ (--images)");
  }
  return found;
}

// At most `max` of the images, evenly spaced over the list (0: all), so a long sequence is
// covered from start to end rather than cut after its first frames.
std::vector<fs::path> Subsample(const std::vector<fs::path>& all, int max) {
  if (max <= 0 || static_cast<size_t>(max) >= all.size()) return all;
  std::vector<fs::path> kept;
  for (int i = 0; i < max; ++i) kept.push_back(all[static_cast<size_t>(i) * all.size() / max]);
  return kept;
}

std::vector<cv::Mat> ExtractAll(const std::vector<fs::path>& images,
                                const features::OrbExtractor& extractor) {
  std::vector<cv::Mat> descriptors;
  descriptors.reserve(images.size());
  const core::Timer timer;
  size_t total = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    const cv::Mat image = cv::imread(images[i].string(), cv::IMREAD_GRAYSCALE);
    if (image.empty()) core::ThrowInputError(images[i].string(), "cannot read the image");
    descriptors.push_back(extractor.Extract(image).descriptors);
    total += descriptors.back().rows;
    if ((i + 1) % 50 == 0 || i + 1 == images.size()) {
      spdlog::info("train-vocabulary: ORB on {}/{} images, {} descriptors, {:.1f} s", i + 1,
                   images.size(), total, timer.ElapsedMs() / 1000.0);
    }
  }
  return descriptors;
}

void RunTrainVocabulary(const TrainVocabularyArgs& args) {
  try {
    args.vocabulary.Check();
  } catch (const std::invalid_argument& e) {
    core::ThrowInputError("--branching/--depth/--max-iterations", e.what());
  }
  try {
    args.orb.Check();
  } catch (const std::invalid_argument& e) {
    core::ThrowInputError("--features", e.what());
  }
  std::vector<fs::path> all;
  for (const std::string& input : args.images) {
    const std::vector<fs::path> found = ImagesOf(input);
    spdlog::info("train-vocabulary: {} images in {}", found.size(), input);
    all.insert(all.end(), found.begin(), found.end());
  }
  const std::vector<fs::path> images = Subsample(all, args.max_images);
  spdlog::info("train-vocabulary: using {} of {} images, {} ORB features each", images.size(),
               all.size(), args.orb.num_features);

  const core::Timer timer;
  const std::vector<cv::Mat> descriptors = ExtractAll(images, features::OrbExtractor(args.orb));
  const double extract_s = timer.ElapsedMs() / 1000.0;
  size_t total = 0;
  for (const cv::Mat& d : descriptors) total += d.rows;
  if (total == 0) core::ThrowInputError("--images", "no ORB features in any of the images");
  spdlog::info("train-vocabulary: clustering {} descriptors, branching {}, depth {}", total,
               args.vocabulary.branching, args.vocabulary.depth);
  const core::Timer train_timer;
  const features::Vocabulary voc = features::Vocabulary::Train(descriptors, args.vocabulary);
  const double train_s = train_timer.ElapsedMs() / 1000.0;
  voc.Save(args.out);
  std::cout << "wrote " << args.out << ": " << voc.num_words() << " words, " << voc.num_nodes()
            << " nodes, " << fs::file_size(args.out) << " bytes; " << voc.num_training_images()
            << " images, " << total << " descriptors; ORB " << extract_s << " s, training "
            << train_s << " s\n";
}

}  // namespace

void AddTrainVocabularyCommand(CLI::App& app) {
  auto args = std::make_shared<TrainVocabularyArgs>();
  CLI::App* cmd = app.add_subcommand(
      "train-vocabulary",
      "Train the bag-of-words vocabulary of place recognition on the ORB features of images");
  cmd->add_option("--images", args->images,
                  "image files or folders (png/jpg, sorted by name; a sequence folder uses its "
                  "camera0/images, a KITTI raw folder its image_02/data)")
      ->required();
  cmd->add_option("--out", args->out, "vocabulary file to write (.dbow)")->required();
  cmd->add_option("--branching", args->vocabulary.branching, "children per tree node")
      ->capture_default_str();
  cmd->add_option("--depth", args->vocabulary.depth, "tree levels below the root")
      ->capture_default_str();
  cmd->add_option("--max-iterations", args->vocabulary.max_iterations,
                  "k-majority iterations per node")
      ->capture_default_str();
  cmd->add_option("--seed", args->vocabulary.seed, "seed of the k-means++ seeding")
      ->capture_default_str();
  cmd->add_option("--max-images", args->max_images,
                  "use at most N images, evenly spaced over all of them (0 = all)")
      ->capture_default_str()
      ->check(NonNegative());
  cmd->add_option("--features", args->orb.num_features, "ORB features per image")
      ->capture_default_str()
      ->check(Positive());
  cmd->callback([args] { RunTrainVocabulary(*args); });
}

}  // namespace dspslam::cli
