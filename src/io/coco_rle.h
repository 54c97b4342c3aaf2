#pragma once
// COCO run-length encoding of binary masks, exactly as pycocotools reads and writes it (so masks
// from YOLO-seg / Detectron exports and the simulator's detections/2d files are interchangeable):
//  - the mask is read in column-major order (x outer, y inner);
//  - the runs alternate starting with background (the first run may be 0);
//  - the compressed "counts" string stores each run (minus the run two places before it, from the
//    fourth run on) in 5-bit groups, least significant first, each as the character 48 + group,
//    +32 when more groups follow; the sign bit 0x10 of the last group sign-extends.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace dspslam::io {

struct Rle {
  int height = 0;
  int width = 0;
  std::vector<uint32_t> counts;  ///< alternating runs, background first, column-major
};

/// Encodes a CV_8UC1 mask (non-zero = foreground).
Rle EncodeRle(const cv::Mat& mask);
/// Encodes the mask `roi_mask` (CV_8UC1) placed at roi.tl() in an image of height × width that
/// is background everywhere else (fast for small objects in large images). Throws
/// std::invalid_argument when the mask is not CV_8UC1 of the ROI's size or the ROI leaves the
/// image.
Rle EncodeRle(const cv::Mat& roi_mask, const cv::Rect& roi, int height, int width);
/// CV_8UC1 mask with 1 for foreground. Throws std::invalid_argument when the counts do not add
/// up to height × width.
cv::Mat DecodeRle(const Rle& rle);
/// Foreground pixel count.
int64_t RleArea(const Rle& rle);
/// COCO's compressed "counts" string.
std::string RleToString(const Rle& rle);
/// Parses a compressed "counts" string; nullopt when it is malformed or does not add up to
/// height × width.
std::optional<Rle> RleFromString(std::string_view counts, int height, int width);

}  // namespace dspslam::io
