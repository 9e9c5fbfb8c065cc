// dbp-train: trains the ANN baseline's network (ann_train.h) on datasets written by
// `dbp-sim dataset`, and writes the model file, its loss curve and a CSV of the curve.
//
//   dbp-train --data DIR [--data DIR ...] --out MODEL.dbpann [--seed N] [--steps N] [--batch N]
//             [--crop PX] [--lr X] [--threads N] [--curve FILE.png] [--csv FILE.csv]
//             [--progress bar|none]
//
// Exit codes: 0 done, 2 bad input (an option, a dataset directory; the message names it), 1 a
// file could not be written or another run-time failure.
#include <cmath>
#include <cstdint>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "dbp/ann.h"
#include "dbp/ann_dataset.h"
#include "dbp/ann_train.h"
#include "dbp/io.h"
#include "progress_bar.h"

namespace {

// The losses against the step, log-scaled, one line per loss.
cv::Mat PlotCurve(const std::vector<dbp::AnnLosses>& curve, const std::string& title) {
  const int w = 900, h = 520, left = 70, right = 170, top = 40, bottom = 50;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  cv::putText(img, title, {left, 25}, font, 0.55, {0, 0, 0}, 1, cv::LINE_AA);
  if (curve.empty()) return img;
  double lo = 1e30, hi = -1e30;
  for (const dbp::AnnLosses& p : curve) {
    for (double v : {p.total, p.quality, p.angle, p.width}) {
      if (v > 0.0 && std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
  }
  if (!(lo < hi)) hi = lo * 10.0 + 1e-9;
  const double l0 = std::floor(std::log10(lo)), l1 = std::ceil(std::log10(hi));
  const int max_step = curve.back().step;
  const auto px = [&](int step, double v) {
    const double fx = static_cast<double>(step) / std::max(1, max_step);
    const double fy = (std::log10(std::max(v, std::pow(10.0, l0))) - l0) / std::max(1.0, l1 - l0);
    return cv::Point(left + static_cast<int>(fx * (w - left - right)),
                     h - bottom - static_cast<int>(fy * (h - top - bottom)));
  };
  cv::rectangle(img, {left, top}, {w - right, h - bottom}, {0, 0, 0}, 1);
  for (double e = l0; e <= l1; e += 1.0) {
    const cv::Point p = px(0, std::pow(10.0, e));
    cv::line(img, p, {w - right, p.y}, {220, 220, 220}, 1);
    std::ostringstream os;
    os << "1e" << static_cast<int>(e);
    cv::putText(img, os.str(), {8, p.y + 5}, font, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (int k = 0; k <= 4; ++k) {
    const int step = max_step * k / 4;
    const cv::Point p = px(step, std::pow(10.0, l0));
    cv::putText(img, std::to_string(step), {p.x - 15, h - bottom + 20}, font, 0.45, {0, 0, 0}, 1,
                cv::LINE_AA);
  }
  cv::putText(img, "step", {(w - right) / 2, h - 10}, font, 0.5, {0, 0, 0}, 1, cv::LINE_AA);
  struct Series {
    const char* name;
    double dbp::AnnLosses::*field;
    cv::Scalar colour;
  };
  const Series series[] = {{"total", &dbp::AnnLosses::total, {0, 0, 0}},
                           {"quality (BCE)", &dbp::AnnLosses::quality, {200, 80, 0}},
                           {"angle (MSE)", &dbp::AnnLosses::angle, {0, 140, 0}},
                           {"width (MSE)", &dbp::AnnLosses::width, {0, 0, 210}}};
  int legend_y = top + 20;
  for (const Series& s : series) {
    std::vector<cv::Point> line;
    for (const dbp::AnnLosses& p : curve) line.push_back(px(p.step, p.*s.field));
    cv::polylines(img, line, false, s.colour, 2, cv::LINE_AA);
    cv::line(img, {w - right + 10, legend_y - 4}, {w - right + 30, legend_y - 4}, s.colour, 2);
    cv::putText(img, s.name, {w - right + 36, legend_y}, font, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
    legend_y += 22;
  }
  return img;
}

std::string QuoteArgument(const std::string& arg) {
  if (!arg.empty() && arg.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                                            "0123456789-_./=:,+%@") == std::string::npos) {
    return arg;
  }
  std::string q = "'";
  for (char c : arg) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

int Run(int argc, char** argv) {
  CLI::App app{"dbp-train: train the ANN baseline's network on dbp-sim dataset directories"};
  std::vector<std::string> data_dirs;
  std::string out, curve_path, csv_path, progress = "bar";
  dbp::AnnTrainOptions options;
  app.add_option("--data", data_dirs, "Dataset directory (dbp-sim dataset --out); repeat for more")
      ->required()
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  app.add_option("--out", out, "Model file to write (.dbpann)")->required();
  app.add_option("--seed", options.seed, "Seed of the initial weights and the crops")
      ->capture_default_str();
  app.add_option("--steps", options.steps, "Optimiser steps")->capture_default_str();
  app.add_option("--batch", options.batch, "Crops per step")->capture_default_str();
  app.add_option("--crop", options.crop_px, "Crop side [px], a multiple of 16")->capture_default_str();
  app.add_option("--lr", options.learning_rate, "Adam's initial learning rate")->capture_default_str();
  app.add_option("--threads", options.threads, "LibTorch threads")->capture_default_str();
  app.add_option("--curve", curve_path, "Loss curve PNG (default: OUT with .png)");
  app.add_option("--csv", csv_path, "Loss curve CSV (default: OUT with .csv)");
  app.add_option("--progress", progress, "bar (on stderr) or none")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (progress != "bar" && progress != "none") {
    throw std::invalid_argument("--progress: expected bar or none, got '" + progress + "'");
  }
  options.Validate();
  const std::string stem = out.size() > 7 && out.substr(out.size() - 7) == ".dbpann"
                               ? out.substr(0, out.size() - 7)
                               : out;
  if (curve_path.empty()) curve_path = stem + ".png";
  if (csv_path.empty()) csv_path = stem + ".csv";

  dbp::AnnDataset data;
  for (const std::string& dir : data_dirs) {
    dbp::AnnDataset d = dbp::LoadAnnDataset(dir);
    if (data.samples.empty()) {
      data.width = d.width;
      data.height = d.height;
    }
    for (dbp::AnnSample& s : d.samples) data.samples.push_back(std::move(s));
  }
  std::cerr << "dbp-train: " << data.samples.size() << " frames from " << data_dirs.size()
            << " dataset(s); " << options.steps << " steps of " << options.batch << " crops of "
            << options.crop_px << " px on " << options.threads << " thread(s)\n";
  dbp::cli::ProgressBar bar("dbp-train", progress == "bar");
  const dbp::AnnTrainResult result = dbp::TrainAnn(data, options, [&](const dbp::AnnLosses& p) {
    std::ostringstream os;
    os.precision(4);
    os << "steps, loss " << p.total << " (quality " << p.quality << ", angle " << p.angle
       << ", width " << p.width << ")";
    bar.Update(p.step, options.steps, os.str());
  });

  std::string command;
  for (int i = 0; i < argc; ++i) command += (i ? " " : "") + QuoteArgument(argv[i]);
  const dbp::AnnLosses& last = result.curve.back();
  nlohmann::json info = {{"command", command},
                         {"seed", options.seed},
                         {"steps", options.steps},
                         {"batch", options.batch},
                         {"crop_px", options.crop_px},
                         {"learning_rate", options.learning_rate},
                         {"threads", options.threads},
                         {"frames", data.samples.size()},
                         {"datasets", data_dirs},
                         {"wall_time_s", result.wall_time_s},
                         {"final_losses",
                          {{"steps_averaged", options.steps - (result.curve.size() > 1
                                                                    ? result.curve[result.curve.size() - 2].step
                                                                    : 0)},
                           {"total", last.total},
                           {"quality", last.quality},
                           {"angle", last.angle},
                           {"width", last.width}}}};
  dbp::SaveAnnModel(out, result.model, info.dump());
  dbp::SavePng(curve_path, PlotCurve(result.curve, "dbp-train: " + std::to_string(data.samples.size()) +
                                                       " frames, seed " + std::to_string(options.seed)));
  std::ostringstream csv;
  csv << "step,total,quality,angle,width\n";
  for (const dbp::AnnLosses& p : result.curve) {
    csv << p.step << ',' << p.total << ',' << p.quality << ',' << p.angle << ',' << p.width << '\n';
  }
  dbp::WriteFileBytes(csv_path, csv.str());
  std::cout << "dbp-train: wrote " << out << " (" << result.model.ParameterCount()
            << " parameters), " << curve_path << ", " << csv_path << "; " << result.wall_time_s
            << " s; final losses: total " << last.total << ", quality " << last.quality
            << ", angle " << last.angle << ", width " << last.width << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::invalid_argument& e) {
    std::cerr << "dbp-train: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "dbp-train: error: " << e.what() << "\n";
    return 1;
  }
}
