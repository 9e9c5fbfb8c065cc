// ANN training data: label maps and the dataset directory (ann_dataset.h).
#include "dbp/ann_dataset.h"

#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "dbp/io.h"

namespace dbp {
namespace {

namespace fs = std::filesystem;

constexpr const char* kFormat = "dbp-ann-dataset";
constexpr int kVersion = 1;

cv::Size LabelSize(int width, int height) {
  const int pw = (width + kAnnPadMultiple - 1) / kAnnPadMultiple * kAnnPadMultiple;
  const int ph = (height + kAnnPadMultiple - 1) / kAnnPadMultiple * kAnnPadMultiple;
  return {pw / kAnnStride, ph / kAnnStride};
}

bool GoodName(const std::string& name) {
  if (name.empty() || name.size() > 200 || name[0] == '.') return false;
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) return false;
  }
  return true;
}

[[noreturn]] void BadDataset(const std::string& where, const std::string& what) {
  throw std::invalid_argument("ANN dataset " + where + ": " + what);
}

}  // namespace

void AnnLabelOptions::Validate() const {
  if (!(along_fraction > 0.0 && along_fraction <= 1.0)) {
    throw std::invalid_argument("labels.along_fraction must be in (0, 1], got " +
                                std::to_string(along_fraction));
  }
  if (!(across_px >= 1.0 && across_px <= 200.0)) {
    throw std::invalid_argument("labels.across_px must be in [1, 200] px, got " +
                                std::to_string(across_px));
  }
}

AnnMaps DrawAnnLabels(int width, int height, const std::vector<AnnGraspLabel>& grasps,
                      const AnnLabelOptions& options) {
  options.Validate();
  if (width < 1 || height < 1 || width > kMaxImageSide || height > kMaxImageSide) {
    throw std::invalid_argument("DrawAnnLabels: bad frame size " + std::to_string(width) + "x" +
                                std::to_string(height));
  }
  const cv::Size size = LabelSize(width, height);
  AnnMaps maps;
  for (cv::Mat* m : {&maps.quality, &maps.cos2, &maps.sin2, &maps.width}) {
    *m = cv::Mat::zeros(size, CV_32FC1);
  }
  cv::Mat inside(size, CV_8UC1);
  for (std::size_t i = 0; i < grasps.size(); ++i) {
    const AnnGraspLabel& g = grasps[i];
    if (!(std::isfinite(g.center_px.x) && std::isfinite(g.center_px.y) &&
          std::isfinite(g.angle_deg) && g.width_px > 0.0 && std::isfinite(g.width_px) &&
          g.width_m > 0.0 && std::isfinite(g.width_m))) {
      throw std::invalid_argument("DrawAnnLabels: grasp " + std::to_string(i) +
                                  " has a non-finite value or a width <= 0");
    }
    // Cell coordinates: cell (c, r) covers pixels [4c, 4c + 4) x [4r, 4r + 4).
    const cv::Point2f centre(static_cast<float>((g.center_px.x + 0.5) / kAnnStride - 0.5),
                             static_cast<float>((g.center_px.y + 0.5) / kAnnStride - 0.5));
    const cv::RotatedRect rect(
        centre,
        cv::Size2f(static_cast<float>(std::max(g.width_px * options.along_fraction, 1.0) / kAnnStride),
                   static_cast<float>(options.across_px / kAnnStride)),
        static_cast<float>(g.angle_deg));
    cv::Point2f corners[4];
    rect.points(corners);
    std::vector<cv::Point> poly;
    for (const cv::Point2f& p : corners) poly.emplace_back(cvRound(p.x), cvRound(p.y));
    inside.setTo(0);
    cv::fillConvexPoly(inside, poly, 255);
    const int cu = cvRound(centre.x), cv_ = cvRound(centre.y);
    if (cu >= 0 && cv_ >= 0 && cu < size.width && cv_ < size.height) inside.at<uint8_t>(cv_, cu) = 255;
    const double a = 2.0 * g.angle_deg * M_PI / 180.0;
    maps.quality.setTo(1.0f, inside);
    maps.cos2.setTo(static_cast<float>(std::cos(a)), inside);
    maps.sin2.setTo(static_cast<float>(std::sin(a)), inside);
    maps.width.setTo(static_cast<float>(g.width_m / kAnnWidthScaleM), inside);
  }
  return maps;
}

AnnDatasetWriter::AnnDatasetWriter(const std::string& dir, int width, int height,
                                   nlohmann::json info)
    : dir_(dir), width_(width), height_(height), info_(std::move(info)) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) {
    throw IoError(dir + ": cannot create the dataset directory" +
                  (ec ? " (" + ec.message() + ")" : std::string(" (a file is in the way)")));
  }
  fs::remove(fs::path(dir) / "dataset.json", ec);
}

void AnnDatasetWriter::Add(const AnnSample& sample) {
  if (!GoodName(sample.name)) {
    throw std::invalid_argument("ANN dataset: bad sample name '" + sample.name +
                                "' (letters, digits, '-', '_', '.')");
  }
  for (const nlohmann::json& e : entries_) {
    if (e["name"] == sample.name) {
      throw std::invalid_argument("ANN dataset: sample '" + sample.name + "' given twice");
    }
  }
  ValidateDepthImage(sample.depth_m, "sample " + sample.name + " depth");
  const cv::Size labels = LabelSize(width_, height_);
  if (sample.depth_m.cols != width_ || sample.depth_m.rows != height_ ||
      (!sample.mask.empty() && sample.mask.size() != sample.depth_m.size()) ||
      sample.labels.quality.size() != labels) {
    throw std::invalid_argument("ANN dataset: sample '" + sample.name +
                                "' does not match the dataset's " + std::to_string(width_) + "x" +
                                std::to_string(height_) + " frames");
  }
  const fs::path d(dir_);
  SaveDepthPng((d / (sample.name + "_depth.png")).string(), sample.depth_m, kAnnDatasetDepthScale);
  const cv::Mat mask =
      sample.mask.empty() ? cv::Mat(sample.depth_m.size(), CV_8UC1, cv::Scalar(255)) : sample.mask;
  SavePng((d / (sample.name + "_mask.png")).string(), mask);
  cv::Mat stacked;
  cv::vconcat(std::vector<cv::Mat>{sample.labels.quality, sample.labels.cos2, sample.labels.sin2,
                                   sample.labels.width},
              stacked);
  SaveNpy((d / (sample.name + "_labels.npy")).string(), stacked);
  nlohmann::json entry = sample.meta;
  entry["name"] = sample.name;
  entries_.push_back(entry);
}

void AnnDatasetWriter::Finish() {
  const cv::Size labels = LabelSize(width_, height_);
  nlohmann::json doc;
  doc["format"] = kFormat;
  doc["version"] = kVersion;
  doc["width"] = width_;
  doc["height"] = height_;
  doc["label_stride"] = kAnnStride;
  doc["label_cols"] = labels.width;
  doc["label_rows"] = labels.height;
  doc["depth_scale_m"] = kAnnDatasetDepthScale;
  doc["info"] = info_;
  doc["samples"] = entries_;
  WriteFileBytes((fs::path(dir_) / "dataset.json").string(), doc.dump(1) + "\n");
}

AnnDataset LoadAnnDataset(const std::string& dir) {
  const fs::path d(dir);
  const std::string index_path = (d / "dataset.json").string();
  if (!fs::is_directory(d)) BadDataset(dir, "not a directory");
  if (!fs::is_regular_file(index_path)) {
    BadDataset(dir, "no dataset.json (write one with dbp-sim dataset --out DIR)");
  }
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(ReadFileBytes(index_path));
  } catch (const nlohmann::json::exception& e) {
    BadDataset(index_path, std::string("not valid JSON (") + e.what() + ")");
  }
  if (!doc.is_object() || doc.value("format", "") != kFormat || doc.value("version", 0) != kVersion) {
    BadDataset(index_path, std::string("expected \"format\": \"") + kFormat +
                               "\" and \"version\": " + std::to_string(kVersion));
  }
  AnnDataset data;
  try {
    data.width = doc.at("width").get<int>();
    data.height = doc.at("height").get<int>();
    if (doc.at("label_stride").get<int>() != kAnnStride) {
      BadDataset(index_path, "label_stride " + doc.at("label_stride").dump() + ", expected " +
                                 std::to_string(kAnnStride));
    }
    if (!doc.at("samples").is_array()) BadDataset(index_path, "\"samples\" is not an array");
  } catch (const nlohmann::json::exception& e) {
    BadDataset(index_path, std::string("a field is missing or of the wrong type (") + e.what() + ")");
  }
  if (data.width < 1 || data.height < 1 || data.width > kMaxImageSide || data.height > kMaxImageSide) {
    BadDataset(index_path, "bad frame size");
  }
  data.info = doc.value("info", nlohmann::json::object());
  const cv::Size labels = LabelSize(data.width, data.height);
  const double scale = doc.value("depth_scale_m", kAnnDatasetDepthScale);
  std::set<std::string> listed;
  for (const nlohmann::json& e : doc["samples"]) {
    if (!e.is_object() || !e.contains("name") || !e["name"].is_string() ||
        !GoodName(e["name"].get<std::string>())) {
      BadDataset(index_path, "a sample without a valid \"name\"");
    }
    AnnSample s;
    s.name = e["name"].get<std::string>();
    if (!listed.insert(s.name).second) BadDataset(index_path, "sample '" + s.name + "' listed twice");
    s.meta = e;
    const std::string depth = (d / (s.name + "_depth.png")).string();
    const std::string mask = (d / (s.name + "_mask.png")).string();
    const std::string npy = (d / (s.name + "_labels.npy")).string();
    for (const std::string& f : {depth, mask, npy}) {
      if (!fs::is_regular_file(f)) BadDataset(f, "missing (listed in dataset.json)");
    }
    cv::Mat stacked;
    try {
      s.depth_m = LoadDepthPng(depth, scale);
      s.mask = LoadMask(mask);
      stacked = LoadDepthNpy(npy, 1.0);
    } catch (const IoError& err) {
      BadDataset(dir, err.what());
    }
    const std::string expected = std::to_string(data.width) + "x" + std::to_string(data.height);
    if (s.depth_m.cols != data.width || s.depth_m.rows != data.height) {
      BadDataset(depth, "is " + std::to_string(s.depth_m.cols) + "x" +
                            std::to_string(s.depth_m.rows) + ", the dataset's frames are " + expected);
    }
    if (s.mask.size() != s.depth_m.size()) {
      BadDataset(mask, "is " + std::to_string(s.mask.cols) + "x" + std::to_string(s.mask.rows) +
                           ", the dataset's frames are " + expected);
    }
    if (stacked.cols != labels.width || stacked.rows != 4 * labels.height) {
      BadDataset(npy, "has shape (" + std::to_string(stacked.rows) + ", " +
                          std::to_string(stacked.cols) + "), expected (" +
                          std::to_string(4 * labels.height) + ", " + std::to_string(labels.width) +
                          ") for " + expected + " frames");
    }
    cv::Mat* maps[4] = {&s.labels.quality, &s.labels.cos2, &s.labels.sin2, &s.labels.width};
    for (int k = 0; k < 4; ++k) {
      *maps[k] = stacked.rowRange(k * labels.height, (k + 1) * labels.height).clone();
      cv::patchNaNs(*maps[k], 0.0);
    }
    data.samples.push_back(std::move(s));
  }
  // Every frame in the directory must be listed: a leftover of another run is a mismatch.
  for (const fs::directory_entry& f : fs::directory_iterator(d)) {
    const std::string name = f.path().filename().string();
    const std::string suffix = "_depth.png";
    if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0 &&
        !listed.count(name.substr(0, name.size() - suffix.size()))) {
      BadDataset(f.path().string(), "is not listed in dataset.json");
    }
  }
  if (data.samples.empty()) BadDataset(index_path, "lists no sample");
  return data;
}

}  // namespace dbp
