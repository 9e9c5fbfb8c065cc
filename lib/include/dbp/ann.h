// The ANN baseline (Method::kAnn): a small fully convolutional network in the manner of GG-CNN
// (Morrison, Corke and Leitner, RSS 2018) that maps a depth image to per-pixel grasp maps, as
// the paper's ANN comparison (its reference [18], a CNN from depth image to grasp pose) does.
// docs/ann.md describes the network, the data it is trained on, the train/test split of the
// catalogue, the training and the inference.
//
// The network (architecture "dbp-ann-v1") sees the depth image at full resolution folded into
// 4 x 4 pixel cells and answers, per cell (a quarter of the image's resolution in u and v):
//   quality q in [0, 1] (sigmoid), cos 2θ and sin 2θ of the closing direction θ (image angle from
//   +u towards +v, as Grasp::angle_deg), and the opening as a fraction of kAnnWidthScaleM.
// The best cell inside the workspace becomes one grasp (PlanAnn); nothing else of the DBP
// pipeline runs.
//
// Depth conventions as in types.h: 0, NaN, inf and negative values are "no reading".
//
// The network needs LibTorch and is built only with the CMake option DBP_BUILD_ANN; without it
// AnnAvailable() is false and every function that needs the network throws
// std::invalid_argument saying so. The input preparation, the model file's header checks and
// the dataset files (ann_dataset.h) never need LibTorch.
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "dbp/types.h"

namespace dbp {

/// The network's name, written in every model file; a file of another architecture is refused.
inline constexpr const char* kAnnArchitecture = "dbp-ann-v1";
/// Side of the square pixel cell the network answers for [px]: its output is 1/4 of the input
/// in u and v.
inline constexpr int kAnnStride = 4;
/// The input is padded to a multiple of this many pixels in u and v (the cell times the two
/// stride-2 stages of the encoder).
inline constexpr int kAnnPadMultiple = 16;
/// The width output is the opening divided by this [m]: the 2F-85's 85 mm stroke.
inline constexpr double kAnnWidthScaleM = 0.085;
/// Heights above the frame's reference depth are divided by this [m] and clamped to [-2, 2].
inline constexpr double kAnnHeightScaleM = 0.1;

/// True when this build has the network (CMake option DBP_BUILD_ANN).
bool AnnAvailable();

/// A bad model file: names the file and what was expected.
class AnnModelError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// The network's two input channels at the image's resolution (padded to kAnnPadMultiple):
/// height above the reference depth (the median reading inside the workspace), divided by
/// kAnnHeightScaleM and clamped to [-2, 2], 0 where there is no reading or outside the
/// workspace; and validity (1 where a reading inside the workspace, else 0). Pure OpenCV.
struct AnnInput {
  cv::Mat height;     ///< CV_32FC1, padded size
  cv::Mat valid;      ///< CV_32FC1, padded size, 0 or 1
  double reference_depth_m = 0.0;  ///< the median reading inside the workspace [m]
  int num_valid = 0;  ///< readings inside the workspace
};
/// Throws std::invalid_argument for a depth image that is not CV_32FC1 or a workspace that does
/// not fit it.
AnnInput PrepareAnnInput(const cv::Mat& depth_m, const Workspace& workspace);

/// The network's answer, per kAnnStride x kAnnStride cell of the padded input.
struct AnnMaps {
  cv::Mat quality;  ///< CV_32FC1 in [0, 1]
  cv::Mat cos2;     ///< CV_32FC1, cos 2θ (not normalised)
  cv::Mat sin2;     ///< CV_32FC1, sin 2θ
  cv::Mat width;    ///< CV_32FC1, opening / kAnnWidthScaleM
};

/// The description of one weight tensor of a model file.
struct AnnTensorInfo {
  std::string name;
  std::vector<int64_t> shape;
};
/// The tensors of the dbp-ann-v1 network, in file order, with their shapes.
std::vector<AnnTensorInfo> AnnTensorLayout();

/// A network with its weights. Copyable (the copy shares nothing with the original). The first
/// model of a process raises glibc's mmap and trim thresholds (mallopt: 64 MB and 256 MB) for the
/// whole process, so that the network's per-call activations are not page-faulted in anew on
/// every plan (docs/ann.md, "Measured costs": the network 18-39 ms per frame before, 9.6-11.9 ms
/// after).
class AnnModel {
 public:
  /// A freshly initialised network (LibTorch's default initialisation, seeded by `seed`).
  /// Throws std::invalid_argument without DBP_BUILD_ANN.
  explicit AnnModel(uint64_t seed);
  AnnModel(const AnnModel& other);
  AnnModel& operator=(const AnnModel& other);
  AnnModel(AnnModel&&) noexcept;
  AnnModel& operator=(AnnModel&&) noexcept;
  ~AnnModel();

  /// Number of trainable parameters.
  int64_t ParameterCount() const;
  /// Every weight, tensor after tensor in AnnTensorLayout() order (for file I/O and tests).
  std::vector<float> Weights() const;
  /// Sets every weight; throws std::invalid_argument unless `weights` has ParameterCount()
  /// finite values.
  void SetWeights(const std::vector<float>& weights);

  /// Runs the network on a prepared input (evaluation mode, no gradient).
  AnnMaps Predict(const AnnInput& input) const;

  struct Impl;  ///< LibTorch internals (lib/src/ann_net.h)
  Impl& impl() { return *impl_; }
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

/// Writes `model` to `path` in the checked format of docs/ann.md ("DBPANN1": magic, JSON header
/// with the architecture and every tensor's name and shape, float32 little-endian weights,
/// FNV-1a 64-bit checksum). `info` is a JSON object stored in the header (how the model was
/// made). Throws IoError if the file cannot be written.
void SaveAnnModel(const std::string& path, const AnnModel& model, const std::string& info_json = "{}");

/// Reads a model file. Throws AnnModelError naming the file and what was expected when it is
/// missing or unreadable, not a model file (another format, e.g. a torch::save archive),
/// truncated, damaged (checksum), of another architecture, or when a tensor is missing, extra,
/// of the wrong shape or holds a non-finite value; std::invalid_argument without DBP_BUILD_ANN.
std::shared_ptr<const AnnModel> LoadAnnModel(const std::string& path);

/// The JSON object `info` stored in a model file's header (checked as LoadAnnModel does, but
/// without LibTorch). Throws AnnModelError.
std::string ReadAnnModelInfo(const std::string& path);

/// Threads LibTorch may use for one inference or training step (process-wide), >= 1. No-op
/// without DBP_BUILD_ANN.
void SetAnnThreads(int threads);

/// How the best cell becomes a grasp.
struct AnnOptions {
  /// The model; must be set for Method::kAnn (dbp plan --model, dbp-sim run --ann-model).
  std::shared_ptr<const AnnModel> model;
  /// Cells with quality below this give no grasp, in [0, 1). Default 0.05: lower answers are the
  /// network saying "no grasp here" (trained against 0 away from grasps).
  double min_quality = 0.05;
  /// The finger tips go this far below the top at the grasp centre (the smallest reading within
  /// the cell and its 8 neighbours) [m], in (0, 0.2]. Default 0.02: the oracle's min_grip_depth_m,
  /// a third of the 2F-85's 60 mm finger.
  double grip_depth_m = 0.02;
  /// The opening is at least this [m], in (0, max_opening_m]. Default 0.02 m.
  double min_opening_m = 0.02;
  /// The opening is at most this [m], > 0. Default 0.085 m (Robotiq 2F-85).
  double max_opening_m = 0.085;
  /// Grasps reported: the best cells, at least `separation_px` apart, >= 1. Default 5.
  int max_grasps = 5;
  /// Least distance between two reported grasp centres [px], >= 0. Default 24 px (about 3 cm at
  /// 0.8 m with fx = 615).
  double separation_px = 24.0;

  /// Throws std::invalid_argument naming the field ("ann.<field>") and the bad value (the model
  /// is checked by Plan, not here).
  void Validate() const;
};

}  // namespace dbp
