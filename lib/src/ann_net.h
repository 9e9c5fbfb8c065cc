// LibTorch internals of the ANN baseline (ann.h): the dbp-ann-v1 network. Only the files built
// with DBP_BUILD_ANN include this header.
#pragma once

#include <torch/torch.h>

#include "dbp/ann.h"

namespace dbp::internal {

// GG-CNN-like encoder-decoder on the 2-channel input folded into 4 x 4 cells (32 channels at a
// quarter of the resolution, channel c * 16 + 4 * dy + dx): a 1x1 cell embedding, two stride-2
// stages, two dilated stages (dilation 2 and 4) for context, and a decoder of nearest upsampling
// with skips from the encoder. Output: 4 channels per cell (quality logit, cos 2θ, sin 2θ,
// width). Tensors are channels-last; transposed convolutions, a first layer on one input
// channel and the default memory format are avoided: LibTorch's CPU kernels for those were
// 5-30x slower per frame.
struct AnnNetImpl : torch::nn::Module {
  AnnNetImpl();
  // x: N x 32 x H/4 x W/4 (InputTensor; H and W multiples of kAnnPadMultiple), channels-last.
  // Returns N x 4 x H/4 x W/4 with channel 0 the raw quality logit.
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Conv2d e1{nullptr}, e2{nullptr}, e3{nullptr}, e4{nullptr}, e5{nullptr};
  torch::nn::Conv2d d1{nullptr}, d2{nullptr}, head{nullptr};
};
TORCH_MODULE(AnnNet);

// The folded (1 x 32 x H/4 x W/4, channels-last) tensor of one prepared input.
torch::Tensor InputTensor(const AnnInput& input);
// The same for the cells [r0, r0 + rows) x [c0, c0 + cols) of `input` into `out` (which must be
// a channels-last float tensor of N x 32 x rows x cols), as item `n`, mirrored in u and/or v.
void FoldInto(const AnnInput& input, int r0, int c0, int rows, int cols, bool flip_u, bool flip_v,
              torch::Tensor& out, int64_t n);

}  // namespace dbp::internal

namespace dbp {
struct AnnModel::Impl {
  internal::AnnNet net;
};
}  // namespace dbp
