#pragma once
// The decoder file (docs/decoder_format.md): binary, little-endian, versioned, checksummed.
// SdfDecoder::Load / Save / ToBytes / FromBytes are the usual entry points; these are the
// pieces they are made of (and what tests use to craft broken files).
#include <cstdint>
#include <string>
#include <string_view>

#include "core/checksum.h"

#include "shape/sdf_decoder.h"

namespace dspslam::shape {

/// First 8 bytes of every decoder file ("\x89DSDF\r\n\x1a": a non-ASCII byte, the name, and a
/// CR-LF and Ctrl-Z pair that reveal text-mode mangling).
inline constexpr std::string_view kDecoderMagic{
    "\x89"
    "DSDF\r\n\x1a",
    8};
/// The format version this code writes and reads.
inline constexpr std::uint32_t kDecoderFormatVersion = 1;
/// Bytes of the trailing checksum.
inline constexpr std::size_t kDecoderChecksumBytes = 4;

/// The file's checksum: CRC-32 (IEEE 802.3 / zlib / PNG: reflected polynomial 0xedb88320,
/// initial value and final xor 0xffffffff), so Python writers can use zlib.crc32.
using core::Crc32;

/// The bytes of a decoder file.
std::string SerializeDecoder(const SdfDecoder& decoder);
/// Parses a decoder file's bytes; `where` (usually the file name) starts every error message.
/// Throws core::InputError("<where>: <field>: <what>").
SdfDecoder ParseDecoder(std::string_view bytes, const std::string& where);

}  // namespace dspslam::shape
