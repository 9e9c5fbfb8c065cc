// Training data of the ANN baseline (ann.h): GG-CNN-style per-cell label maps drawn around grasp
// centres, and the dataset directory that `dbp-sim dataset` writes and `dbp-train` reads. No
// LibTorch needed. docs/ann.md describes the files.
//
// A dataset directory holds dataset.json (format "dbp-ann-dataset", version 1: the frame size,
// the label stride and one entry per sample) and, per sample NAME, NAME_depth.png (16-bit depth,
// kAnnDatasetDepthScale metres per unit, 0 = no reading), NAME_mask.png (8-bit workspace mask)
// and NAME_labels.npy (float32, shape (4 * rows, cols): the quality, cos 2θ, sin 2θ and width
// maps one under the other, rows x cols the label cells of the padded frame).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "dbp/ann.h"

namespace dbp {

/// Depth PNG unit of a dataset [m]: 0.1 mm (a 16-bit PNG then spans 6.5 m).
inline constexpr double kAnnDatasetDepthScale = 0.0001;

/// One grasp to draw into the label maps (image frame, as Grasp).
struct AnnGraspLabel {
  cv::Point2d center_px;
  double angle_deg = 0.0;  ///< closing direction, from +u towards +v
  double width_px = 0.0;   ///< opening in the image [px], > 0
  double width_m = 0.0;    ///< opening [m], > 0
};

/// How a grasp is drawn (GG-CNN: the middle third of the grasp rectangle).
struct AnnLabelOptions {
  /// Length of the drawn rectangle along the closing direction, as a fraction of width_px, in
  /// (0, 1]. Default 1/3 (GG-CNN).
  double along_fraction = 1.0 / 3.0;
  /// Its size across the closing direction [px], in [1, 200]. Default 12 px: half the 2F-85's
  /// 22 mm pad at 0.85 m with fx = 615 (8 px), grown to three label cells.
  double across_px = 12.0;
  void Validate() const;
};

/// The label maps of a width x height frame (padded to kAnnPadMultiple, one value per
/// kAnnStride cell): 1 / cos 2θ / sin 2θ / width_m / kAnnWidthScaleM inside each grasp's
/// rectangle, 0 elsewhere. Later grasps overwrite earlier ones where they overlap, so give the
/// best last. Throws std::invalid_argument for a bad size, options or label.
AnnMaps DrawAnnLabels(int width, int height, const std::vector<AnnGraspLabel>& grasps,
                      const AnnLabelOptions& options = AnnLabelOptions());

/// One training sample.
struct AnnSample {
  std::string name;  ///< letters, digits, '-', '_' and '.'
  cv::Mat depth_m;   ///< CV_32FC1 [m]
  cv::Mat mask;      ///< CV_8UC1 workspace mask, depth's size (empty = all inside)
  AnnMaps labels;    ///< DrawAnnLabels' maps for the depth's size
  nlohmann::json meta = nlohmann::json::object();  ///< recorded in dataset.json
};

/// Writes samples into a dataset directory (created if missing; an existing dataset.json is
/// replaced). Finish() writes dataset.json; without it the directory is not a dataset.
class AnnDatasetWriter {
 public:
  /// `info` is stored in dataset.json (how the data were made). Throws IoError if the directory
  /// cannot be made.
  AnnDatasetWriter(const std::string& dir, int width, int height,
                   nlohmann::json info = nlohmann::json::object());
  /// Throws std::invalid_argument for a sample of another size, a bad name or one given twice;
  /// IoError if a file cannot be written.
  void Add(const AnnSample& sample);
  void Finish();
  int size() const { return static_cast<int>(entries_.size()); }

 private:
  std::string dir_;
  int width_, height_;
  nlohmann::json info_;
  nlohmann::json entries_ = nlohmann::json::array();
};

/// A dataset as read back.
struct AnnDataset {
  int width = 0, height = 0;
  nlohmann::json info;
  std::vector<AnnSample> samples;
};

/// Reads a dataset directory. Throws std::invalid_argument naming the file when dataset.json is
/// missing or not a dbp-ann-dataset of version 1, a listed file is missing or unreadable, a
/// depth, mask or label file has another size than the dataset's frames, or a *_depth.png in the
/// directory is not listed.
AnnDataset LoadAnnDataset(const std::string& dir);

}  // namespace dbp
