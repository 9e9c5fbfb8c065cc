// The ANN baseline in a build without LibTorch (DBP_BUILD_ANN off): every function that needs
// the network says so.
#include <stdexcept>

#include "dbp/ann.h"
#include "dbp/ann_train.h"

namespace dbp {
namespace {
[[noreturn]] void NoAnn(const std::string& what) {
  throw std::invalid_argument(what + ": this build has no ANN (configure with -DDBP_BUILD_ANN=ON "
                                     "and LibTorch installed, see README)");
}
}  // namespace

struct AnnModel::Impl {};

bool AnnAvailable() { return false; }
void SetAnnThreads(int) {}

AnnModel::AnnModel(uint64_t) { NoAnn("AnnModel"); }
AnnModel::AnnModel(const AnnModel&) { NoAnn("AnnModel"); }
AnnModel& AnnModel::operator=(const AnnModel&) { NoAnn("AnnModel"); }
AnnModel::AnnModel(AnnModel&&) noexcept = default;
AnnModel& AnnModel::operator=(AnnModel&&) noexcept = default;
AnnModel::~AnnModel() = default;
int64_t AnnModel::ParameterCount() const { NoAnn("AnnModel"); }
std::vector<float> AnnModel::Weights() const { NoAnn("AnnModel"); }
void AnnModel::SetWeights(const std::vector<float>&) { NoAnn("AnnModel"); }
AnnMaps AnnModel::Predict(const AnnInput&) const { NoAnn("AnnModel"); }

AnnTrainResult TrainAnn(const AnnDataset&, const AnnTrainOptions&,
                        const std::function<void(const AnnLosses&)>&) {
  NoAnn("TrainAnn");
}

std::shared_ptr<const AnnModel> LoadAnnModel(const std::string& path) {
  NoAnn("method ann (model " + path + ")");
}

}  // namespace dbp
