// Training of the ANN baseline (ann_train.h), with LibTorch.
#include "dbp/ann_train.h"

#include <chrono>
#include <cmath>
#include <random>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "ann_net.h"
#include "dbp/check.h"

namespace dbp {
namespace {

// One sample ready for cropping: the prepared input and the labels with a loss mask.
struct Prepared {
  AnnInput input;
  AnnMaps labels;          // label cells (the padded frame / kAnnStride)
  cv::Mat has_reading;     // CV_32FC1 per cell: 1 if any pixel of the cell has a reading
  std::vector<cv::Point> positives;  // cells with quality > 0
};

Prepared Prepare(const AnnSample& s) {
  Prepared p;
  Workspace ws;
  ws.mask = s.mask;
  p.input = PrepareAnnInput(s.depth_m, ws);
  p.labels = s.labels;
  const cv::Size cells(p.input.height.cols / kAnnStride, p.input.height.rows / kAnnStride);
  DBP_CHECK(p.labels.quality.size() == cells);
  cv::resize(p.input.valid, p.has_reading, cells, 0, 0, cv::INTER_AREA);
  cv::threshold(p.has_reading, p.has_reading, 0.0, 1.0, cv::THRESH_BINARY);
  for (int r = 0; r < cells.height; ++r) {
    for (int c = 0; c < cells.width; ++c) {
      if (p.labels.quality.at<float>(r, c) > 0.0f) p.positives.emplace_back(c, r);
    }
  }
  return p;
}

}  // namespace

void AnnTrainOptions::Validate() const {
  const auto bad = [](const std::string& field, const std::string& range, double v) {
    std::ostringstream os;
    os << field << " must be " << range << ", got " << v;
    throw std::invalid_argument(os.str());
  };
  if (steps < 1 || steps > 10000000) bad("steps", "in [1, 1e7]", steps);
  if (batch < 1 || batch > 1024) bad("batch", "in [1, 1024]", batch);
  if (crop_px < 32 || crop_px > 1024 || crop_px % kAnnPadMultiple != 0) {
    bad("crop_px", "a multiple of 16 in [32, 1024]", crop_px);
  }
  if (!(learning_rate > 0.0 && learning_rate <= 1.0)) bad("learning_rate", "in (0, 1]", learning_rate);
  if (!(positive_fraction >= 0.0 && positive_fraction <= 1.0)) {
    bad("positive_fraction", "in [0, 1]", positive_fraction);
  }
  if (threads < 1 || threads > 256) bad("threads", "in [1, 256]", threads);
  if (log_every < 1) bad("log_every", ">= 1", log_every);
}

AnnTrainResult TrainAnn(const AnnDataset& data, const AnnTrainOptions& options,
                        const std::function<void(const AnnLosses&)>& progress) {
  options.Validate();
  if (data.samples.empty()) throw std::invalid_argument("TrainAnn: the dataset has no sample");
  const auto start = std::chrono::steady_clock::now();
  SetAnnThreads(options.threads);
  at::globalContext().setFlushDenormal(true);
  std::vector<Prepared> samples;
  samples.reserve(data.samples.size());
  for (const AnnSample& s : data.samples) {
    samples.push_back(Prepare(s));
    if (samples.back().input.height.rows < options.crop_px ||
        samples.back().input.height.cols < options.crop_px) {
      throw std::invalid_argument("TrainAnn: sample '" + s.name + "' is smaller than crop_px = " +
                                  std::to_string(options.crop_px));
    }
  }

  AnnTrainResult result{AnnModel(options.seed), {}, 0.0};
  internal::AnnNet& net = result.model.impl().net;
  net->train();
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(options.learning_rate));
  std::mt19937_64 rng(options.seed);
  const auto uniform = [&](int n) {  // in [0, n)
    return static_cast<int>(std::uniform_int_distribution<int>(0, n - 1)(rng));
  };
  const int cells = options.crop_px / kAnnStride;
  const int64_t b = options.batch;
  const auto cl = torch::TensorOptions().dtype(torch::kFloat32).memory_format(torch::MemoryFormat::ChannelsLast);
  torch::Tensor x = torch::empty({b, 2 * kAnnStride * kAnnStride, cells, cells}, cl);
  torch::Tensor y = torch::empty({b, 4, cells, cells}, torch::kFloat32);   // q, cos, sin, width
  torch::Tensor m = torch::empty({b, 1, cells, cells}, torch::kFloat32);   // has a reading
  AnnLosses window;
  int in_window = 0;
  for (int step = 1; step <= options.steps; ++step) {
    for (int64_t i = 0; i < b; ++i) {
      const Prepared& p = samples[static_cast<std::size_t>(uniform(static_cast<int>(samples.size())))];
      const int rows = p.labels.quality.rows, cols = p.labels.quality.cols;
      int r0, c0;
      const bool positive = !p.positives.empty() &&
                            std::uniform_real_distribution<double>(0.0, 1.0)(rng) < options.positive_fraction;
      if (positive) {
        const cv::Point cell = p.positives[static_cast<std::size_t>(uniform(static_cast<int>(p.positives.size())))];
        r0 = std::clamp(cell.y - cells / 2 + uniform(cells / 2 + 1) - cells / 4, 0, rows - cells);
        c0 = std::clamp(cell.x - cells / 2 + uniform(cells / 2 + 1) - cells / 4, 0, cols - cells);
      } else {
        r0 = uniform(rows - cells + 1);
        c0 = uniform(cols - cells + 1);
      }
      const bool flip_u = uniform(2) == 1, flip_v = uniform(2) == 1;
      internal::FoldInto(p.input, r0, c0, cells, cells, flip_u, flip_v, x, i);
      float* yl = y.data_ptr<float>() + i * 4 * cells * cells;
      float* ml = m.data_ptr<float>() + i * cells * cells;
      const cv::Mat* maps[4] = {&p.labels.quality, &p.labels.cos2, &p.labels.sin2, &p.labels.width};
      const float sin_sign = flip_u != flip_v ? -1.0f : 1.0f;
      for (int r = 0; r < cells; ++r) {
        const int rs = r0 + (flip_v ? cells - 1 - r : r);
        for (int c = 0; c < cells; ++c) {
          const int cs = c0 + (flip_u ? cells - 1 - c : c);
          for (int k = 0; k < 4; ++k) {
            float v = maps[k]->at<float>(rs, cs);
            if (k == 2) v *= sin_sign;
            yl[(k * cells + r) * cells + c] = v;
          }
          ml[r * cells + c] = p.has_reading.at<float>(rs, cs);
        }
      }
    }
    // Cosine decay of the learning rate to a tenth.
    const double lr = options.learning_rate *
                      (0.1 + 0.45 * (1.0 + std::cos(M_PI * (step - 1) / std::max(1, options.steps - 1))));
    for (auto& group : adam.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    }
    adam.zero_grad();
    const torch::Tensor out = net->forward(x).contiguous();
    const torch::Tensor q = y.narrow(1, 0, 1);
    const torch::Tensor pos = (q > 0).to(torch::kFloat32);
    const torch::Tensor n_read = m.sum().clamp_min(1.0);
    const torch::Tensor n_pos = pos.sum().clamp_min(1.0);
    const torch::Tensor q_loss =
        (torch::binary_cross_entropy_with_logits(out.narrow(1, 0, 1), q, {}, {},
                                                 at::Reduction::None) * m).sum() / n_read;
    const torch::Tensor a_loss = ((out.narrow(1, 1, 2) - y.narrow(1, 1, 2)).square() * pos).sum() / n_pos;
    const torch::Tensor w_loss = ((out.narrow(1, 3, 1) - y.narrow(1, 3, 1)).square() * pos).sum() / n_pos;
    const torch::Tensor loss = q_loss + a_loss + w_loss;
    loss.backward();
    adam.step();
    window.total += loss.item<double>();
    window.quality += q_loss.item<double>();
    window.angle += a_loss.item<double>();
    window.width += w_loss.item<double>();
    ++in_window;
    if (step % options.log_every == 0 || step == options.steps) {
      AnnLosses point = window;
      point.step = step;
      for (double* v : {&point.total, &point.quality, &point.angle, &point.width}) *v /= in_window;
      result.curve.push_back(point);
      if (progress) progress(point);
      window = AnnLosses();
      in_window = 0;
    }
  }
  net->eval();
  result.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace dbp
