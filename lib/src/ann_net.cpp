// The dbp-ann-v1 network with LibTorch (built with DBP_BUILD_ANN).
#include "ann_net.h"

#include <mutex>
#include <sstream>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "ann_internal.h"
#include "dbp/check.h"

namespace dbp {
namespace internal {
namespace {

torch::nn::Conv2d Conv(int64_t in, int64_t out, int64_t k, int64_t stride = 1,
                       int64_t dilation = 1) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, k)
                               .stride(stride)
                               .padding(dilation * (k / 2))
                               .dilation(dilation));
}

torch::Tensor Up(const torch::Tensor& x) {
  return torch::upsample_nearest2d(x, std::vector<int64_t>{x.size(2) * 2, x.size(3) * 2});
}

}  // namespace

AnnNetImpl::AnnNetImpl() {
  e1 = register_module("e1", Conv(2 * kAnnStride * kAnnStride, 16, 1));
  e2 = register_module("e2", Conv(16, 32, 3, 2));
  e3 = register_module("e3", Conv(32, 32, 3, 2));
  e4 = register_module("e4", Conv(32, 32, 3, 1, 2));
  e5 = register_module("e5", Conv(32, 32, 3, 1, 4));
  d1 = register_module("d1", Conv(64, 16, 3));
  d2 = register_module("d2", Conv(32, 16, 1));
  head = register_module("head", Conv(16, 4, 1));
}

torch::Tensor AnnNetImpl::forward(const torch::Tensor& x) {
  const torch::Tensor a = torch::relu(e1(x));                                  // H/4, 16
  const torch::Tensor b = torch::relu(e2(a));                                  // H/8, 32
  const torch::Tensor c = torch::relu(e5(torch::relu(e4(torch::relu(e3(b)))))); // H/16, 32
  const torch::Tensor d = torch::relu(d1(torch::cat({Up(c), b}, 1)));          // H/8, 16
  const torch::Tensor e = torch::relu(d2(torch::cat({Up(d), a}, 1)));          // H/4, 16
  return head(e);
}

void FoldInto(const AnnInput& input, int r0, int c0, int rows, int cols, bool flip_u, bool flip_v,
              torch::Tensor& out, int64_t n) {
  constexpr int kS = kAnnStride, kC = 2 * kAnnStride * kAnnStride;
  DBP_CHECK(out.is_contiguous(torch::MemoryFormat::ChannelsLast) && out.size(1) == kC &&
            out.size(2) == rows && out.size(3) == cols);
  DBP_CHECK(r0 >= 0 && c0 >= 0 && (r0 + rows) * kS <= input.height.rows &&
            (c0 + cols) * kS <= input.height.cols);
  // Channels-last: element (n, ch, r, c) at ((n * rows + r) * cols + c) * kC + ch.
  float* base = out.data_ptr<float>() + n * rows * cols * kC;
  for (int ch = 0; ch < 2; ++ch) {
    const cv::Mat& m = ch == 0 ? input.height : input.valid;
    for (int r = 0; r < rows; ++r) {
      const int rs = flip_v ? rows - 1 - r : r;
      for (int dy = 0; dy < kS; ++dy) {
        const int ds = flip_v ? kS - 1 - dy : dy;
        const float* src = m.ptr<float>((r0 + rs) * kS + ds) + c0 * kS;
        for (int c = 0; c < cols; ++c) {
          const int cs = flip_u ? cols - 1 - c : c;
          float* cell = base + (static_cast<int64_t>(r) * cols + c) * kC + ch * kS * kS + dy * kS;
          for (int dx = 0; dx < kS; ++dx) {
            cell[dx] = src[cs * kS + (flip_u ? kS - 1 - dx : dx)];
          }
        }
      }
    }
  }
}

torch::Tensor InputTensor(const AnnInput& input) {
  DBP_CHECK(input.height.type() == CV_32FC1 && input.valid.size() == input.height.size());
  const int rows = input.height.rows / kAnnStride, cols = input.height.cols / kAnnStride;
  torch::Tensor t = torch::empty({1, 2 * kAnnStride * kAnnStride, rows, cols},
                                 torch::TensorOptions().dtype(torch::kFloat32).memory_format(
                                     torch::MemoryFormat::ChannelsLast));
  FoldInto(input, 0, 0, rows, cols, false, false, t, 0);
  return t;
}

// LibTorch allocates every activation of a forward pass anew (1-2 MB each at 640 x 480) and frees
// it at the end. With glibc's adaptive thresholds the freed top of the heap is trimmed back to
// the kernel, so every plan page-faulted its activations in again as fresh zeroed pages: the
// network took 18-39 ms per frame instead of 9.5 (ann_benchmark, one thread). Keeping up to
// 256 MB of freed heap and serving blocks below 64 MB from it removes that; it applies to the
// whole process, once, when the first ANN model is made.
void KeepFreedMemoryForTheNetwork() {
#if defined(__GLIBC__)
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 64 << 20);
    mallopt(M_TRIM_THRESHOLD, 256 << 20);
  });
#endif
}

}  // namespace internal

bool AnnAvailable() { return true; }

void SetAnnThreads(int threads) {
  if (threads < 1) throw std::invalid_argument("ANN threads must be >= 1, got " + std::to_string(threads));
  torch::set_num_threads(threads);
}

AnnModel::AnnModel(uint64_t seed) : impl_(std::make_unique<Impl>()) {
  internal::KeepFreedMemoryForTheNetwork();
  torch::manual_seed(seed);
  impl_->net = internal::AnnNet();
  const std::vector<AnnTensorInfo> layout = AnnTensorLayout();
  const auto params = impl_->net->named_parameters();
  DBP_CHECK(params.size() == layout.size());
  for (std::size_t i = 0; i < layout.size(); ++i) {
    DBP_CHECK_MSG(params[i].key() == layout[i].name && params[i].value().sizes().vec() == layout[i].shape,
                  params[i].key());
  }
}

AnnModel::AnnModel(const AnnModel& other) : AnnModel(0) { SetWeights(other.Weights()); }
AnnModel& AnnModel::operator=(const AnnModel& other) {
  if (this != &other) SetWeights(other.Weights());
  return *this;
}
AnnModel::AnnModel(AnnModel&&) noexcept = default;
AnnModel& AnnModel::operator=(AnnModel&&) noexcept = default;
AnnModel::~AnnModel() = default;

int64_t AnnModel::ParameterCount() const {
  int64_t n = 0;
  for (const torch::Tensor& p : impl_->net->parameters()) n += p.numel();
  return n;
}

std::vector<float> AnnModel::Weights() const {
  std::vector<float> out;
  out.reserve(static_cast<std::size_t>(ParameterCount()));
  for (const torch::Tensor& p : impl_->net->parameters()) {
    const torch::Tensor c = p.detach().contiguous();
    out.insert(out.end(), c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  }
  return out;
}

void AnnModel::SetWeights(const std::vector<float>& weights) {
  if (static_cast<int64_t>(weights.size()) != ParameterCount()) {
    throw std::invalid_argument("ANN weights: expected " + std::to_string(ParameterCount()) +
                                " values, got " + std::to_string(weights.size()));
  }
  for (float w : weights) {
    if (!std::isfinite(w)) throw std::invalid_argument("ANN weights: a value is not finite");
  }
  torch::NoGradGuard no_grad;
  std::size_t at = 0;
  for (torch::Tensor& p : impl_->net->parameters()) {
    const torch::Tensor src =
        torch::from_blob(const_cast<float*>(weights.data() + at), p.sizes(), torch::kFloat32);
    p.copy_(src);
    at += static_cast<std::size_t>(p.numel());
  }
}

AnnMaps AnnModel::Predict(const AnnInput& input) const {
  if (input.height.empty() || input.height.rows % kAnnPadMultiple != 0 ||
      input.height.cols % kAnnPadMultiple != 0) {
    throw std::invalid_argument("ANN input: expected a prepared input (PrepareAnnInput) whose sides "
                                "are multiples of 16");
  }
  torch::NoGradGuard no_grad;
  // Denormal activations cost tens of cycles each on x86; flushing them (this thread's MXCSR)
  // changes values below 1e-38 only.
  at::globalContext().setFlushDenormal(true);
  internal::AnnNet& net = impl_->net;
  net->eval();
  const torch::Tensor out = net->forward(internal::InputTensor(input)).contiguous();
  const int h = static_cast<int>(out.size(2)), w = static_cast<int>(out.size(3));
  const float* data = out.data_ptr<float>();
  AnnMaps maps;
  cv::Mat* dst[4] = {&maps.quality, &maps.cos2, &maps.sin2, &maps.width};
  for (int c = 0; c < 4; ++c) {
    cv::Mat(h, w, CV_32FC1, const_cast<float*>(data + static_cast<std::size_t>(c) * h * w))
        .copyTo(*dst[c]);
  }
  // Quality is a logit in the network; the sigmoid here keeps it in [0, 1].
  cv::exp(-maps.quality, maps.quality);
  maps.quality = 1.0 / (1.0 + maps.quality);
  return maps;
}

std::shared_ptr<const AnnModel> LoadAnnModel(const std::string& path) {
  const internal::AnnModelFile file = internal::ReadAnnModelFile(path);
  auto model = std::make_shared<AnnModel>(0);
  model->SetWeights(file.weights);
  return model;
}

}  // namespace dbp
