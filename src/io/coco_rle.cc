#include "io/coco_rle.h"

#include <stdexcept>

namespace dspslam::io {

Rle EncodeRle(const cv::Mat& mask) {
  return EncodeRle(mask, cv::Rect(0, 0, mask.cols, mask.rows), mask.rows, mask.cols);
}

Rle EncodeRle(const cv::Mat& roi_mask, const cv::Rect& roi, int height, int width) {
  if (roi_mask.type() != CV_8UC1 || roi_mask.rows != roi.height || roi_mask.cols != roi.width ||
      roi.x < 0 || roi.y < 0 || roi.x + roi.width > width || roi.y + roi.height > height) {
    throw std::invalid_argument(
        "io::EncodeRle: the mask must be CV_8UC1 of the ROI's size, inside the image");
  }
  Rle rle;
  rle.height = height;
  rle.width = width;
  const int64_t total = static_cast<int64_t>(height) * width;
  auto value = [&](int64_t idx) {
    const int x = static_cast<int>(idx / height), y = static_cast<int>(idx % height);
    if (x < roi.x || x >= roi.x + roi.width || y < roi.y || y >= roi.y + roi.height) return false;
    return roi_mask.at<uint8_t>(y - roi.y, x - roi.x) != 0;
  };
  // Linear (column-major) indices where the value changes; everything outside the ROI is 0.
  std::vector<int64_t> toggles;
  for (int x = roi.x; x < roi.x + roi.width; ++x) {
    for (int y = roi.y; y < roi.y + roi.height; ++y) {
      const int64_t idx = static_cast<int64_t>(x) * height + y;
      const bool prev = idx > 0 && value(idx - 1);
      if (roi_mask.at<uint8_t>(y - roi.y, x - roi.x) != 0 ? !prev : prev) toggles.push_back(idx);
    }
    // The pixel after the column's last ROI row, when it lies outside the ROI.
    const int64_t next = static_cast<int64_t>(x) * height + roi.y + roi.height;
    if (roi.height > 0 && next < total) {
      const int nx = static_cast<int>(next / height), ny = static_cast<int>(next % height);
      const bool inside =
          nx >= roi.x && nx < roi.x + roi.width && ny >= roi.y && ny < roi.y + roi.height;
      if (!inside && value(next - 1)) toggles.push_back(next);
    }
  }
  int64_t last = 0;
  for (int64_t t : toggles) {
    rle.counts.push_back(static_cast<uint32_t>(t - last));
    last = t;
  }
  rle.counts.push_back(static_cast<uint32_t>(total - last));
  return rle;
}

cv::Mat DecodeRle(const Rle& rle) {
  const int64_t total = static_cast<int64_t>(rle.height) * rle.width;
  int64_t sum = 0;
  for (uint32_t c : rle.counts) sum += c;
  if (sum != total)
    throw std::invalid_argument("io::DecodeRle: counts do not add up to height × width");
  cv::Mat m(rle.height, rle.width, CV_8UC1, cv::Scalar(0));
  int64_t pos = 0;
  bool v = false;
  for (uint32_t c : rle.counts) {
    if (v) {
      for (int64_t i = pos; i < pos + c; ++i) {
        m.at<uint8_t>(static_cast<int>(i % rle.height), static_cast<int>(i / rle.height)) = 1;
      }
    }
    pos += c;
    v = !v;
  }
  return m;
}

int64_t RleArea(const Rle& rle) {
  int64_t a = 0;
  for (size_t i = 1; i < rle.counts.size(); i += 2) a += rle.counts[i];
  return a;
}

std::string RleToString(const Rle& rle) {
  std::string s;
  const auto& c = rle.counts;
  for (size_t i = 0; i < c.size(); ++i) {
    int64_t x = static_cast<int64_t>(c[i]);
    if (i > 2) x -= static_cast<int64_t>(c[i - 2]);
    bool more = true;
    while (more) {
      char ch = static_cast<char>(x & 0x1f);
      x >>= 5;  // arithmetic shift (C++20)
      more = (ch & 0x10) ? x != -1 : x != 0;
      if (more) ch |= 0x20;
      s.push_back(static_cast<char>(ch + 48));
    }
  }
  return s;
}

std::optional<Rle> RleFromString(std::string_view s, int height, int width) {
  if (height < 0 || width < 0) return std::nullopt;
  Rle rle;
  rle.height = height;
  rle.width = width;
  size_t p = 0;
  int64_t sum = 0;
  while (p < s.size()) {
    int64_t x = 0;
    int k = 0;
    bool more = true;
    while (more) {
      if (p >= s.size() || k > 12) return std::nullopt;
      const int c = static_cast<int>(static_cast<unsigned char>(s[p])) - 48;
      if (c < 0 || c > 63) return std::nullopt;
      x |= static_cast<int64_t>(c & 0x1f) << (5 * k);
      more = (c & 0x20) != 0;
      ++p;
      ++k;
      if (!more && (c & 0x10)) x |= static_cast<int64_t>(-1) * (int64_t{1} << (5 * k));
    }
    if (rle.counts.size() > 2) x += static_cast<int64_t>(rle.counts[rle.counts.size() - 2]);
    if (x < 0 || x > 0xffffffffLL) return std::nullopt;
    rle.counts.push_back(static_cast<uint32_t>(x));
    sum += x;
  }
  if (sum != static_cast<int64_t>(height) * width) return std::nullopt;
  return rle;
}

}  // namespace dspslam::io
