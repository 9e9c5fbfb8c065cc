// File I/O: depth images, masks, intrinsics. The only part of libdbp that touches files.
// Every loader throws dbp::IoError whose message starts with the file's path and says what is
// wrong with it ("depth.png: 8-bit greyscale PNG, expected 16-bit single-channel"). A missing
// file, a directory, an empty or truncated file and a file of the wrong kind are all IoErrors;
// no loader crashes, hangs or returns a partial image. Bad arguments that are not about the
// file's content (a non-positive depth scale, an image of the wrong type given to a saver) throw
// std::invalid_argument naming the argument and its value.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

#include "dbp/planner.h"
#include "dbp/types.h"

namespace dbp {

class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Largest image a loader accepts (per side) before allocating: 16384 px.
constexpr int kMaxImageSide = 16384;

/// Largest file ReadFileBytes reads by default: 1 GiB (a 16384 x 16384 16-bit PNG is at most
/// about 512 MiB; NPY data is read without this limit after its header has been checked).
constexpr std::size_t kMaxFileBytes = std::size_t{1} << 30;

/// Reads a whole regular file. Throws IoError ("<path>: ...") if it does not exist, is a
/// directory or another non-regular file (a device or a pipe could block forever), cannot be
/// read, is empty, or is larger than `max_bytes`.
std::string ReadFileBytes(const std::string& path, std::size_t max_bytes = kMaxFileBytes);

/// Writes `bytes` to `path`, replacing it. Throws IoError naming the path if it cannot.
void WriteFileBytes(const std::string& path, const std::string& bytes);

/// 16-bit single-channel PNG, value * scale_m_per_unit = metres; 0 = no reading (becomes 0).
/// Rejects 8-bit, colour, truncated and non-PNG files, and declared sizes above kMaxImageSide
/// (checked in the header before decoding). scale_m_per_unit must be finite and > 0
/// (std::invalid_argument otherwise). Result CV_32FC1 [m].
cv::Mat LoadDepthPng(const std::string& path, double scale_m_per_unit = 0.001);

/// NPY v1/v2/v3, little- or big-endian float32, float64 or uint16 (uint16 is scaled by
/// scale_m_per_unit), C or Fortran order, shape (H, W) or (H, W, 1). NaN/inf/0 stay as they are
/// (all mean "no reading"). Result CV_32FC1 [m]. The byte orders '|' and '=' are read as the
/// host's, as numpy does. Rejects other dtypes ("<i8", "<f2", "|b1", structured), other ranks,
/// sides above kMaxImageSide (before allocating) and a data length that does not match the shape
/// (truncated or trailing bytes).
cv::Mat LoadDepthNpy(const std::string& path, double scale_m_per_unit = 0.001);

/// Dispatches on the file's magic bytes (PNG or NPY), not on its name.
cv::Mat LoadDepth(const std::string& path, double scale_m_per_unit = 0.001);

/// 8-bit (or 16-bit) single-channel PNG mask; non-zero = inside. Returns CV_8UC1 (0/255).
/// Colour or grey+alpha PNGs, other bit depths and non-PNG files are IoErrors.
cv::Mat LoadMask(const std::string& path);

/// Intrinsics from a text file with a 3x3 K (fx 0 cx / 0 fy cy / 0 0 1, whitespace-separated) or
/// JSON {"fx", "fy", "cx", "cy", optional "width", "height"} (detected by a first non-space
/// character '{'). Validated: every entry finite, fx and fy > 0, no skew (K[0][1] = 0), K[1][0] = 0
/// and a bottom row 0 0 1 (each within 1e-6); JSON keys other than these six are errors. Width and
/// height are 0 (not given) for a text K. Throws IoError naming the file and the field.
Intrinsics LoadIntrinsics(const std::string& path);
/// Reads places to avoid (failure memory, PlanInput::avoid), as `dbp-sim` writes them for an
/// external planner's {avoid}: {"frame": "camera", "places": [{"p_C_m": [x, y, z],
/// "radius_m": r}, ...]} (camera frame, metres; "frame" is optional but must be "camera" when
/// given). Throws IoError naming the file and the field ("places[2].radius_m") and the bad value.
std::vector<AvoidPlace> LoadAvoidPlaces(const std::string& path);
/// Writes `places` in the form LoadAvoidPlaces reads (numbers in full precision). Throws
/// std::invalid_argument for invalid places, IoError if unwritable.
void SaveAvoidPlaces(const std::string& path, const std::vector<AvoidPlace>& places);

/// Writes {"fx", "fy", "cx", "cy", "width", "height"} as JSON that LoadIntrinsics reads back to
/// the same values. Throws std::invalid_argument for invalid intrinsics, IoError if unwritable.
void SaveIntrinsicsJson(const std::string& path, const Intrinsics& intrinsics);

/// Writes metres as a 16-bit PNG (round(d / scale), 0 for no reading or out of range).
/// depth_m must be CV_32FC1 and scale finite and > 0 (std::invalid_argument otherwise).
void SaveDepthPng(const std::string& path, const cv::Mat& depth_m, double scale_m_per_unit = 0.001);
/// Writes a CV_32FC1 image as NPY v1.0 little-endian float32 (H, W).
void SaveNpy(const std::string& path, const cv::Mat& image_f32);
/// Writes any 8-bit or 16-bit image with 1 or 3 channels as PNG (std::invalid_argument otherwise).
void SavePng(const std::string& path, const cv::Mat& image);

}  // namespace dbp
