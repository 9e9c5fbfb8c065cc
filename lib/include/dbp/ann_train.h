// Training of the ANN baseline's network (ann.h) on a dataset (ann_dataset.h): seeded, on the
// CPU. `dbp-train` is its command line; docs/ann.md gives the recipe and the shipped model's
// record.
//
// Each step draws `batch` crops of crop_px x crop_px pixels from the samples (a seeded
// std::mt19937_64): with probability positive_fraction centred on a random labelled cell, else
// anywhere, each mirrored in u and/or v at random (sin 2θ changes sign under one mirror). The
// loss is GG-CNN's per-cell regression with the quality as a logistic output: binary cross
// entropy of the quality over the cells with a reading, plus the mean squared errors of
// cos 2θ, sin 2θ and the width over the labelled cells. Adam; the learning rate falls along a
// cosine to a tenth over the steps.
//
// Determinism: the same data, options and seed give the same weights, bit for bit, with the
// same number of threads on the same machine (LibTorch's CPU convolutions split their work by
// thread count; tests/lib/ann_train_test.cpp checks two runs).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "dbp/ann.h"
#include "dbp/ann_dataset.h"

namespace dbp {

struct AnnTrainOptions {
  /// Seed of the initial weights and of every random draw.
  uint64_t seed = 1;
  /// Optimiser steps, in [1, 1e7]. Default 4000.
  int steps = 4000;
  /// Crops per step, in [1, 1024]. Default 16.
  int batch = 16;
  /// Crop side [px], a multiple of kAnnPadMultiple in [32, 1024]. Default 128 (32 x 32 cells).
  int crop_px = 128;
  /// Adam's initial learning rate, in (0, 1]. Default 2e-3.
  double learning_rate = 2e-3;
  /// Share of crops centred on a labelled cell, in [0, 1]. Default 0.7.
  double positive_fraction = 0.7;
  /// LibTorch threads, in [1, 256]. Default 2 (the project's CI and developer machines).
  int threads = 2;
  /// A curve point (losses averaged over the steps since the last) every this many steps, >= 1.
  /// Default 50.
  int log_every = 50;

  /// Throws std::invalid_argument naming the field and the value.
  void Validate() const;
};

/// Mean losses over some steps.
struct AnnLosses {
  int step = 0;          ///< the last step of the window (1-based)
  double total = 0.0;
  double quality = 0.0;  ///< binary cross entropy
  double angle = 0.0;    ///< MSE of cos 2θ plus MSE of sin 2θ
  double width = 0.0;    ///< MSE of the width output
};

struct AnnTrainResult {
  AnnModel model;
  std::vector<AnnLosses> curve;  ///< every log_every steps
  double wall_time_s = 0.0;
};

/// Trains a network from AnnModel(options.seed). `progress` (if set) is called with each curve
/// point. Throws std::invalid_argument for bad options, an empty dataset or samples smaller
/// than a crop; std::invalid_argument saying so without DBP_BUILD_ANN.
AnnTrainResult TrainAnn(const AnnDataset& data, const AnnTrainOptions& options,
                        const std::function<void(const AnnLosses&)>& progress = {});

}  // namespace dbp
