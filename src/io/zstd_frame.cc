#include "io/zstd_frame.h"

#include <zstd.h>

#include <memory>
#include <stdexcept>

#include "core/error.h"

namespace dspslam::io {

std::string CompressZstd(std::string_view bytes, int level) {
  std::string frame(ZSTD_compressBound(bytes.size()), '\0');
  const std::unique_ptr<ZSTD_CCtx, size_t (*)(ZSTD_CCtx*)> ctx(ZSTD_createCCtx(), ZSTD_freeCCtx);
  ZSTD_CCtx_setParameter(ctx.get(), ZSTD_c_compressionLevel, level);
  ZSTD_CCtx_setParameter(ctx.get(), ZSTD_c_checksumFlag, 1);
  const size_t size =
      ZSTD_compress2(ctx.get(), frame.data(), frame.size(), bytes.data(), bytes.size());
  if (ZSTD_isError(size)) {
    throw std::runtime_error(std::string("zstd compression failed: ") + ZSTD_getErrorName(size));
  }
  frame.resize(size);
  return frame;
}

std::string DecompressZstd(std::string_view frame, std::size_t expected_bytes,
                           const std::filesystem::path& path) {
  const unsigned long long content = ZSTD_getFrameContentSize(frame.data(), frame.size());
  if (content != expected_bytes) {
    core::ThrowInputError(path.string(), "compressed data does not hold the " +
                                             std::to_string(expected_bytes) +
                                             " bytes the header announces; corrupt file?");
  }
  std::string bytes(expected_bytes, '\0');
  const size_t got = ZSTD_decompress(bytes.data(), bytes.size(), frame.data(), frame.size());
  if (ZSTD_isError(got) || got != bytes.size()) {
    core::ThrowInputError(path.string(),
                          std::string("corrupt compressed data (zstd: ") +
                              (ZSTD_isError(got) ? ZSTD_getErrorName(got) : "short") + ")");
  }
  return bytes;
}

}  // namespace dspslam::io
