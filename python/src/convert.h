// Conversions between numpy arrays / Python values and the library's types, shared by every part
// of the extension. Every check raises TypeError (wrong dtype or kind of object) or ValueError
// (wrong shape, size or value) naming the Python argument ("depth", "mask", "intrinsics[0][1]")
// and what was given.
#pragma once

#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <opencv2/core.hpp>

#include "dbp/planner.h"
#include "dbp/types.h"

namespace dbp::python {

namespace py = pybind11;

/// A depth image in metres (CV_32FC1) from a numpy array: float32 (shared with the array when it
/// is C-contiguous and native-endian, else copied), float64 (converted), or uint16 (times
/// `depth_scale` [m per unit], which must be finite and > 0). Shape (H, W) or (H, W, 1), H, W >= 1.
/// The returned Mat keeps the array alive while it shares its memory.
cv::Mat DepthFromArray(const py::handle& array, const std::string& what, double depth_scale);

/// A workspace mask (CV_8UC1, non-zero = inside) from a uint8 or bool array of shape (H, W),
/// shared with the array when contiguous.
cv::Mat MaskFromArray(const py::handle& array, const std::string& what);

/// Intrinsics from a 3x3 array-like K (checked as LoadIntrinsics checks a file's K), a dict
/// {"fx", "fy", "cx", "cy"[, "width", "height"]} or an Intrinsics object; validated.
Intrinsics IntrinsicsFromPython(const py::handle& value, const std::string& what);

/// A 64-bit unsigned seed from a Python int; ValueError "<what>: expected an integer in
/// [0, 2^64 - 1], got ..." otherwise.
uint64_t SeedFromPython(const py::handle& value, const std::string& what);

/// (u0, v0, u1, v1) -> the ROI, checked against a width x height image like `dbp plan --roi`.
cv::Rect RoiFromPython(const py::handle& value, int width, int height, const std::string& what);

/// A numpy view of `mat` (1 or more channels of uint8, uint16, int32, float32 or float64) that
/// keeps the Mat's buffer alive; no copy. An empty Mat gives None.
py::object ArrayFromMat(const cv::Mat& mat);

/// "WxH" of an image.
std::string SizeText(int width, int height);

/// The Python repr() of a value, for messages.
std::string Repr(const py::handle& value);

/// Fixed-size Eigen vectors and matrices from array-likes, with a ValueError naming `what`.
Eigen::Vector2d Vector2FromPython(const py::handle& value, const std::string& what);
Eigen::Vector3d Vector3FromPython(const py::handle& value, const std::string& what);
Eigen::Matrix3d Matrix3FromPython(const py::handle& value, const std::string& what);

/// Failure-memory places from a sequence of AvoidPlace objects, dicts {"p_C", "radius_m"} or
/// (p_C, radius_m) pairs; validated (ValidateAvoidPlaces). None gives none.
std::vector<AvoidPlace> AvoidFromPython(const py::handle& value);

}  // namespace dbp::python
