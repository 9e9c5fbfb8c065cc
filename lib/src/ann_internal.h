// Internals of the ANN baseline shared by its LibTorch and LibTorch-free files.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "dbp/ann.h"
#include "dbp/planner.h"

namespace dbp::internal {

uint64_t Fnv1a64(const char* data, std::size_t size);

// A model file's contents after every check of LoadAnnModel.
struct AnnModelFile {
  std::string info_json;
  std::vector<float> weights;  // AnnTensorLayout() order
};
// Throws AnnModelError naming `path` (ann.h, LoadAnnModel).
AnnModelFile ReadAnnModelFile(const std::string& path);
// The bytes of a model file holding `weights` (AnnTensorLayout() order).
std::string AnnModelBytes(const std::vector<float>& weights, const std::string& info_json);

// Plan() for Method::kAnn on a depth image whose far readings are already dropped.
void PlanAnn(const cv::Mat& depth_m, const PlanInput& input, const PlannerOptions& options,
             PlanResult& result);

}  // namespace dbp::internal
