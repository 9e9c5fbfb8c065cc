#include "convert.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

namespace dbp::python {
namespace {

// Tolerance of the K structure checks (0 skew, bottom row 0 0 1): LoadIntrinsics' own.
constexpr double kStructureTolerance = 1e-6;

std::string ShapeText(const py::array& a) {
  std::ostringstream os;
  os << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i);
  os << (a.ndim() == 1 ? ",)" : ")");
  return os.str();
}

std::string Num(double value) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), value);
  return std::string(buf, r.ptr);
}

std::string DtypeText(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

// The array `value` as an ndarray (np.asarray for array-likes), or a TypeError.
py::array AsArray(const py::handle& value, const std::string& what, const std::string& expected) {
  if (value.is_none()) throw py::type_error(what + ": expected " + expected + ", got None");
  py::object a;
  try {
    a = py::module_::import("numpy").attr("asarray")(value);
  } catch (const py::error_already_set&) {
    throw py::type_error(what + ": expected " + expected + ", got " +
                         py::str(py::type::handle_of(value).attr("__name__")).cast<std::string>());
  }
  if (py::str(a.attr("dtype").attr("kind")).cast<std::string>() == "O") {
    throw py::type_error(what + ": expected " + expected + ", got an array of Python objects");
  }
  return a.cast<py::array>();
}

// A C-contiguous, native-byte-order version of `a` (the same array when it already is).
py::array Contiguous(const py::array& a) {
  py::object np = py::module_::import("numpy");
  py::object out = np.attr("ascontiguousarray")(a);
  if (!out.attr("dtype").attr("isnative").cast<bool>()) {
    out = out.attr("astype")(out.attr("dtype").attr("newbyteorder")("="));
  }
  return out.cast<py::array>();
}

// (H, W) of an image array of shape (H, W) or (H, W, 1), with H, W >= 1.
std::pair<int, int> ImageShape(const py::array& a, const std::string& what) {
  const bool ok = a.ndim() == 2 || (a.ndim() == 3 && a.shape(2) == 1);
  if (!ok) {
    throw py::value_error(what + ": expected shape (H, W) or (H, W, 1), got " + ShapeText(a));
  }
  if (a.shape(0) < 1 || a.shape(1) < 1) {
    throw py::value_error(what + ": the image is empty, shape " + ShapeText(a));
  }
  constexpr py::ssize_t kMax = std::numeric_limits<int>::max();
  if (a.shape(0) > kMax || a.shape(1) > kMax) {
    throw py::value_error(what + ": shape " + ShapeText(a) + " is too large");
  }
  return {static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1))};
}

// A Mat over the memory of `a` (C-contiguous) that holds a reference to it: the reference is
// dropped, with the GIL, when the last Mat sharing the buffer is released.
class ArrayAllocator : public cv::MatAllocator {
 public:
  cv::UMatData* allocate(int, const int*, int, void*, size_t*, cv::AccessFlag,
                         cv::UMatUsageFlags) const override {
    return nullptr;  // never asked to allocate: only Wrap creates its UMatData
  }
  bool allocate(cv::UMatData*, cv::AccessFlag, cv::UMatUsageFlags) const override { return false; }
  void deallocate(cv::UMatData* u) const override {
    if (!u) return;
    {
      py::gil_scoped_acquire gil;
      Py_XDECREF(static_cast<PyObject*>(u->userdata));
    }
    delete u;
  }

  cv::Mat Wrap(const py::array& a, int rows, int cols, int type) const {
    cv::Mat m(rows, cols, type, const_cast<void*>(a.data()));
    auto* u = new cv::UMatData(this);
    u->data = u->origdata = m.data;
    u->size = m.total() * m.elemSize();
    u->refcount = 1;
    u->userdata = a.ptr();
    u->flags |= cv::UMatData::USER_ALLOCATED;
    Py_INCREF(a.ptr());
    m.u = u;
    m.allocator = const_cast<ArrayAllocator*>(this);
    return m;
  }
};

const ArrayAllocator& Allocator() {
  static const ArrayAllocator* allocator = new ArrayAllocator();  // lives as long as the process
  return *allocator;
}

constexpr const char* kDepthTypes = "a numpy array of float32/float64 metres or uint16 units";

}  // namespace

std::string SizeText(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

std::string Repr(const py::handle& value) { return py::repr(value).cast<std::string>(); }

cv::Mat DepthFromArray(const py::handle& value, const std::string& what, double depth_scale) {
  const py::array raw = AsArray(value, what, kDepthTypes);
  const auto [rows, cols] = ImageShape(raw, what);
  const char kind = py::str(raw.dtype().attr("kind")).cast<std::string>()[0];
  const int size = static_cast<int>(raw.itemsize());
  const py::array a = Contiguous(raw);
  if (kind == 'f' && size == 4) return Allocator().Wrap(a, rows, cols, CV_32FC1);
  if (kind == 'f' && size == 8) {
    cv::Mat out;
    Allocator().Wrap(a, rows, cols, CV_64FC1).convertTo(out, CV_32F, 1.0);
    return out;
  }
  if (kind == 'u' && size == 2) {
    if (!(depth_scale > 0.0) || !std::isfinite(depth_scale)) {
      throw py::value_error("depth_scale: expected a finite number > 0 [m per unit], got " +
                            Num(depth_scale));
    }
    cv::Mat out;
    Allocator().Wrap(a, rows, cols, CV_16UC1).convertTo(out, CV_32F, depth_scale);
    return out;
  }
  throw py::type_error(what + ": dtype " + DtypeText(raw) +
                       " is not supported: expected float32 or float64 [m], or uint16 (times "
                       "depth_scale)");
}

cv::Mat MaskFromArray(const py::handle& value, const std::string& what) {
  const py::array raw = AsArray(value, what, "a numpy array of uint8 or bool (non-zero = inside)");
  const auto [rows, cols] = ImageShape(raw, what);
  const std::string kind = py::str(raw.dtype().attr("kind")).cast<std::string>();
  if (!((kind == "u" || kind == "b") && raw.itemsize() == 1)) {
    throw py::type_error(what + ": dtype " + DtypeText(raw) +
                         " is not supported: expected uint8 or bool (non-zero = inside)");
  }
  return Allocator().Wrap(Contiguous(raw), rows, cols, CV_8UC1);
}

Intrinsics IntrinsicsFromPython(const py::handle& value, const std::string& what) {
  Intrinsics k;
  if (py::isinstance<Intrinsics>(value)) {
    k = value.cast<Intrinsics>();
  } else if (py::isinstance<py::dict>(value)) {
    static const char* const kKeys[] = {"fx", "fy", "cx", "cy", "width", "height"};
    for (const auto& item : value.cast<py::dict>()) {
      const std::string key = py::str(item.first).cast<std::string>();
      if (std::find(std::begin(kKeys), std::end(kKeys), key) == std::end(kKeys)) {
        throw py::value_error(what + ": unknown key '" + key +
                              "' (expected fx, fy, cx, cy and optionally width, height)");
      }
    }
    const py::dict d = value.cast<py::dict>();
    auto number = [&](const char* key) {
      if (!d.contains(key)) throw py::value_error(what + ": missing key '" + key + "'");
      try {
        return py::float_(d[key]).cast<double>();
      } catch (const py::error_already_set&) {
        throw py::type_error(what + "." + key + ": expected a number, got " + Repr(d[key]));
      }
    };
    auto integer = [&](const char* key) {
      if (!d.contains(key)) return 0;
      const py::object v = d[key];
      if (!py::isinstance<py::int_>(v) || py::isinstance<py::bool_>(v)) {
        throw py::type_error(what + "." + key + ": expected an integer [px], got " + Repr(v));
      }
      const long long n = v.cast<long long>();
      if (n < 0 || n > std::numeric_limits<int>::max()) {
        throw py::value_error(what + "." + key + ": expected an integer >= 0 [px], got " +
                              std::to_string(n));
      }
      return static_cast<int>(n);
    };
    k.fx = number("fx");
    k.fy = number("fy");
    k.cx = number("cx");
    k.cy = number("cy");
    k.width = integer("width");
    k.height = integer("height");
  } else {
    const py::array raw = AsArray(
        value, what, "a 3x3 matrix K, a dict {fx, fy, cx, cy[, width, height]} or dbp.Intrinsics");
    if (raw.ndim() != 2 || raw.shape(0) != 3 || raw.shape(1) != 3) {
      throw py::value_error(what + ": expected a 3x3 matrix K, got shape " + ShapeText(raw));
    }
    py::array_t<double, py::array::c_style | py::array::forcecast> m;
    try {
      m = raw.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
    } catch (const py::cast_error&) {
      throw py::type_error(what + ": dtype " + DtypeText(raw) + " is not a number");
    }
    const auto kk = m.unchecked<2>();
    static const char* const kNames[9] = {"[0][0] (fx)", "[0][1] (skew)", "[0][2] (cx)",
                                          "[1][0]",      "[1][1] (fy)",   "[1][2] (cy)",
                                          "[2][0]",      "[2][1]",        "[2][2]"};
    for (int i = 0; i < 9; ++i) {
      if (!std::isfinite(kk(i / 3, i % 3))) {
        throw py::value_error(what + kNames[i] + " = " + Num(kk(i / 3, i % 3)) +
                              ", expected a finite number");
      }
    }
    if (std::abs(kk(0, 1)) > kStructureTolerance) {
      throw py::value_error(what + kNames[1] + " = " + Num(kk(0, 1)) +
                            ", expected 0 (skewed pixels are not supported)");
    }
    if (std::abs(kk(1, 0)) > kStructureTolerance) {
      throw py::value_error(what + kNames[3] + " = " + Num(kk(1, 0)) + ", expected 0");
    }
    if (std::abs(kk(2, 0)) > kStructureTolerance || std::abs(kk(2, 1)) > kStructureTolerance ||
        std::abs(kk(2, 2) - 1.0) > kStructureTolerance) {
      throw py::value_error(what + ": bottom row of K is " + Num(kk(2, 0)) + " " + Num(kk(2, 1)) +
                            " " + Num(kk(2, 2)) + ", expected 0 0 1");
    }
    k.fx = kk(0, 0);
    k.cx = kk(0, 2);
    k.fy = kk(1, 1);
    k.cy = kk(1, 2);
  }
  k.Validate();  // "intrinsics.fx must be > 0 ..." as ValueError
  return k;
}

uint64_t SeedFromPython(const py::handle& value, const std::string& what) {
  const std::string expected = what + ": expected an integer in [0, 2^64 - 1], got ";
  if (!py::isinstance<py::int_>(value) || py::isinstance<py::bool_>(value)) {
    throw py::type_error(expected + Repr(value));
  }
  const py::int_ n = value.cast<py::int_>();
  if (n < py::int_(0) || n > py::int_(std::numeric_limits<uint64_t>::max())) {
    throw py::value_error(expected + Repr(value));
  }
  return n.cast<uint64_t>();
}

cv::Rect RoiFromPython(const py::handle& value, int width, int height, const std::string& what) {
  const std::string expected = what + ": expected (u0, v0, u1, v1) (four integers, pixels), got ";
  std::vector<py::object> items;
  if (!py::isinstance<py::sequence>(value) || py::isinstance<py::str>(value)) {
    throw py::type_error(expected + Repr(value));
  }
  for (const py::handle& item : value.cast<py::sequence>()) {
    const py::object index = py::module_::import("operator").attr("index");
    try {
      items.push_back(index(item));
    } catch (const py::error_already_set&) {
      throw py::type_error(expected + Repr(value));
    }
  }
  if (items.size() != 4) throw py::value_error(expected + Repr(value));
  long long v[4];
  for (int i = 0; i < 4; ++i) v[i] = items[i].cast<long long>();
  if (!(0 <= v[0] && v[0] < v[2] && v[2] <= width && 0 <= v[1] && v[1] < v[3] && v[3] <= height)) {
    throw py::value_error(what + " " + Repr(value) + ": must satisfy 0 <= u0 < u1 <= " +
                          std::to_string(width) + " and 0 <= v0 < v1 <= " + std::to_string(height) +
                          " (the depth image is " + SizeText(width, height) + ")");
  }
  return cv::Rect(static_cast<int>(v[0]), static_cast<int>(v[1]), static_cast<int>(v[2] - v[0]),
                  static_cast<int>(v[3] - v[1]));
}

py::object ArrayFromMat(const cv::Mat& mat) {
  if (mat.empty()) return py::none();
  py::dtype dtype;
  switch (mat.depth()) {
    case CV_8U:
      dtype = py::dtype::of<uint8_t>();
      break;
    case CV_16U:
      dtype = py::dtype::of<uint16_t>();
      break;
    case CV_32S:
      dtype = py::dtype::of<int32_t>();
      break;
    case CV_32F:
      dtype = py::dtype::of<float>();
      break;
    case CV_64F:
      dtype = py::dtype::of<double>();
      break;
    default:
      throw std::logic_error("ArrayFromMat: unsupported image type " +
                             cv::typeToString(mat.type()));
  }
  std::vector<py::ssize_t> shape = {mat.rows, mat.cols};
  std::vector<py::ssize_t> strides = {static_cast<py::ssize_t>(mat.step[0]),
                                      static_cast<py::ssize_t>(mat.elemSize())};
  if (mat.channels() > 1) {
    shape.push_back(mat.channels());
    strides.push_back(static_cast<py::ssize_t>(mat.elemSize1()));
  }
  // The capsule owns a Mat header sharing the buffer: the buffer lives as long as the array.
  auto* keep = new cv::Mat(mat);
  py::capsule owner(keep, [](void* p) { delete static_cast<cv::Mat*>(p); });
  return py::array(dtype, shape, strides, keep->data, owner);
}

namespace {

template <int N>
Eigen::Matrix<double, N, 1> VectorFromPython(const py::handle& value, const std::string& what) {
  const std::string expected = what + ": expected " + std::to_string(N) + " finite numbers, got ";
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(value);
  } catch (const py::error_already_set&) {
  }
  if (!a || a.ndim() != 1 || a.shape(0) != N) throw py::value_error(expected + Repr(value));
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = a.at(i);
  if (!v.allFinite()) throw py::value_error(expected + Repr(value));
  return v;
}

}  // namespace

Eigen::Vector2d Vector2FromPython(const py::handle& value, const std::string& what) {
  return VectorFromPython<2>(value, what);
}

Eigen::Vector3d Vector3FromPython(const py::handle& value, const std::string& what) {
  return VectorFromPython<3>(value, what);
}

Eigen::Matrix3d Matrix3FromPython(const py::handle& value, const std::string& what) {
  const std::string expected = what + ": expected a 3x3 matrix of finite numbers, got ";
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(value);
  } catch (const py::error_already_set&) {
  }
  if (!a || a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3) {
    throw py::value_error(expected + Repr(value));
  }
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = a.at(r, c);
  }
  if (!m.allFinite()) throw py::value_error(expected + Repr(value));
  return m;
}

std::vector<AvoidPlace> AvoidFromPython(const py::handle& value) {
  std::vector<AvoidPlace> places;
  if (value.is_none()) return places;
  if (!py::isinstance<py::sequence>(value) || py::isinstance<py::str>(value)) {
    throw py::type_error(
        "avoid: expected a list of dbp.AvoidPlace, {p_C, radius_m} dicts or "
        "(p_C, radius_m) pairs, got " +
        Repr(value));
  }
  int i = 0;
  for (const py::handle& item : value.cast<py::sequence>()) {
    const std::string field = "avoid[" + std::to_string(i++) + "]";
    AvoidPlace place;
    if (py::isinstance<AvoidPlace>(item)) {
      place = item.cast<AvoidPlace>();
    } else if (py::isinstance<py::dict>(item)) {
      const py::dict d = item.cast<py::dict>();
      for (const auto& entry : d) {
        const std::string key = py::str(entry.first).cast<std::string>();
        if (key != "p_C" && key != "radius_m") {
          throw py::value_error(field + ": unknown key '" + key + "' (expected p_C, radius_m)");
        }
      }
      if (!d.contains("p_C")) throw py::value_error(field + ": missing key 'p_C'");
      place.p_C = Vector3FromPython(d["p_C"], field + ".p_C");
      if (d.contains("radius_m")) place.radius_m = py::float_(d["radius_m"]).cast<double>();
    } else if (py::isinstance<py::sequence>(item) && py::len(item) == 2) {
      const py::sequence pair = item.cast<py::sequence>();
      place.p_C = Vector3FromPython(pair[0], field + ".p_C");
      place.radius_m = py::float_(pair[1]).cast<double>();
    } else {
      throw py::type_error(field +
                           ": expected a dbp.AvoidPlace, a dict {p_C, radius_m} or a "
                           "(p_C, radius_m) pair, got " +
                           Repr(item));
    }
    places.push_back(place);
  }
  ValidateAvoidPlaces(places);
  return places;
}

}  // namespace dbp::python
