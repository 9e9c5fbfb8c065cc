// ANN training data (ann_dataset.h): label maps and the dataset directory's checks.
#include "dbp/ann_dataset.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "dbp/io.h"
#include "fixture.h"

namespace dbp {
namespace {

namespace fs = std::filesystem;

TEST(AnnLabels, AGraspFillsTheMiddleThirdOfItsRectangleAlongItsAngle) {
  // A horizontal grasp 60 px wide at (100, 50) in a 200 x 100 frame: cells of 4 px, so the
  // rectangle is 20 px (5 cells) along u and 12 px (3 cells) along v around cell (24.75, 12.25).
  const AnnGraspLabel g{{99.5, 49.5}, 0.0, 60.0, 0.05};
  const AnnMaps m = DrawAnnLabels(200, 100, {g});
  ASSERT_EQ(m.quality.size(), cv::Size(52, 28));  // 208 x 112 padded, / 4
  EXPECT_EQ(m.quality.at<float>(12, 24), 1.0f);
  EXPECT_EQ(m.quality.at<float>(12, 22), 1.0f);  // 2 cells along the closing direction
  EXPECT_EQ(m.quality.at<float>(12, 18), 0.0f);  // beyond the middle third
  EXPECT_EQ(m.quality.at<float>(16, 24), 0.0f);  // across, beyond 1.5 cells
  EXPECT_FLOAT_EQ(m.cos2.at<float>(12, 24), 1.0f);
  EXPECT_FLOAT_EQ(m.sin2.at<float>(12, 24), 0.0f);
  EXPECT_NEAR(m.width.at<float>(12, 24), 0.05 / 0.085, 1e-6);
  EXPECT_EQ(m.cos2.at<float>(0, 0), 0.0f);
  // Turned by 90 degrees: the rectangle runs along v, and cos 2θ = -1.
  const AnnMaps v = DrawAnnLabels(200, 100, {{{99.5, 49.5}, 90.0, 60.0, 0.05}});
  EXPECT_EQ(v.quality.at<float>(10, 24), 1.0f);
  EXPECT_EQ(v.quality.at<float>(12, 22), 0.0f);
  EXPECT_FLOAT_EQ(v.cos2.at<float>(12, 24), -1.0f);
  EXPECT_NEAR(v.sin2.at<float>(12, 24), 0.0f, 1e-6);
  // 45 degrees: sin 2θ = 1.
  EXPECT_NEAR(DrawAnnLabels(200, 100, {{{99.5, 49.5}, 45.0, 60.0, 0.05}}).sin2.at<float>(12, 24),
              1.0f, 1e-6);
}

TEST(AnnLabels, ATinyGraspStillMarksItsCentreCellAndLaterGraspsWin) {
  const AnnMaps m = DrawAnnLabels(64, 64, {{{30.0, 30.0}, 0.0, 1.0, 0.02}, {{30.0, 30.0}, 90.0, 1.0, 0.04}});
  EXPECT_EQ(m.quality.at<float>(7, 7), 1.0f);
  EXPECT_FLOAT_EQ(m.cos2.at<float>(7, 7), -1.0f);  // the second one
  EXPECT_NEAR(m.width.at<float>(7, 7), 0.04 / 0.085, 1e-6);
  EXPECT_THROW(DrawAnnLabels(64, 64, {{{30.0, 30.0}, 0.0, 0.0, 0.02}}), std::invalid_argument);
  AnnLabelOptions bad;
  bad.across_px = 0.0;
  EXPECT_THROW(DrawAnnLabels(64, 64, {}, bad), std::invalid_argument);
}

// A two-sample dataset of 48 x 32 frames in a fresh directory.
fs::path TinyDataset(const std::string& name) {
  const fs::path dir = test::TestTempDir("ann_dataset_test") / name;
  fs::remove_all(dir);
  AnnDatasetWriter w(dir.string(), 48, 32, {{"note", "tiny"}});
  for (int i = 0; i < 2; ++i) {
    AnnSample s;
    s.name = "frame" + std::to_string(i);
    s.depth_m = test::FlatDepth(48, 32, 0.8f + 0.01f * i);
    test::AddBoxTop(s.depth_m, 10, 10, 20, 20, 0.75f);
    s.labels = DrawAnnLabels(48, 32, {{{15.0, 15.0}, 30.0, 20.0, 0.03}});
    s.meta = {{"seed", i}};
    w.Add(s);
  }
  w.Finish();
  return dir;
}

TEST(AnnDataset, WritesAndReadsBack) {
  const fs::path dir = TinyDataset("good");
  const AnnDataset d = LoadAnnDataset(dir.string());
  EXPECT_EQ(d.width, 48);
  EXPECT_EQ(d.height, 32);
  EXPECT_EQ(d.info.at("note"), "tiny");
  ASSERT_EQ(d.samples.size(), 2u);
  const AnnSample& s = d.samples[1];
  EXPECT_EQ(s.name, "frame1");
  EXPECT_EQ(s.meta.at("seed"), 1);
  EXPECT_NEAR(s.depth_m.at<float>(0, 0), 0.81f, 1e-4);  // 0.1 mm units
  EXPECT_NEAR(s.depth_m.at<float>(15, 15), 0.75f, 1e-4);
  EXPECT_EQ(s.mask.at<uint8_t>(0, 0), 255);
  ASSERT_EQ(s.labels.quality.size(), cv::Size(12, 8));
  EXPECT_EQ(s.labels.quality.at<float>(3, 3), 1.0f);
  EXPECT_NEAR(s.labels.cos2.at<float>(3, 3), std::cos(M_PI / 3), 1e-6);
  EXPECT_NEAR(s.labels.sin2.at<float>(3, 3), std::sin(M_PI / 3), 1e-6);
}

// Expects LoadAnnDataset(dir) to throw std::invalid_argument naming every one of `parts`.
void ExpectRefused(const fs::path& dir, std::initializer_list<std::string> parts) {
  try {
    LoadAnnDataset(dir.string());
    ADD_FAILURE() << "accepted " << dir;
  } catch (const std::invalid_argument& e) {
    for (const std::string& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
}

TEST(AnnDataset, MissingOrMismatchedFilesAreRefusedByName) {
  const fs::path none = test::TestTempDir("ann_dataset_test") / "empty";
  fs::create_directories(none);
  ExpectRefused(none, {"no dataset.json"});
  ExpectRefused(none / "nowhere", {"not a directory"});

  fs::path dir = TinyDataset("missing");
  fs::remove(dir / "frame1_labels.npy");
  ExpectRefused(dir, {(dir / "frame1_labels.npy").string(), "missing"});

  dir = TinyDataset("wrong_size");
  SaveDepthPng((dir / "frame0_depth.png").string(), test::FlatDepth(40, 32, 0.8f), 0.0001);
  ExpectRefused(dir, {(dir / "frame0_depth.png").string(), "40x32", "48x32"});

  dir = TinyDataset("wrong_labels");
  SaveNpy((dir / "frame0_labels.npy").string(), cv::Mat::zeros(8, 12, CV_32FC1));
  ExpectRefused(dir, {(dir / "frame0_labels.npy").string(), "(8, 12)", "(32, 12)"});

  dir = TinyDataset("unlisted");
  SaveDepthPng((dir / "stray_depth.png").string(), test::FlatDepth(48, 32, 0.8f), 0.0001);
  ExpectRefused(dir, {(dir / "stray_depth.png").string(), "not listed"});

  dir = TinyDataset("foreign_index");
  std::ofstream(dir / "dataset.json") << R"({"format": "something-else", "version": 1})";
  ExpectRefused(dir, {(dir / "dataset.json").string(), "dbp-ann-dataset"});

  dir = TinyDataset("broken_png");
  std::ofstream(dir / "frame1_mask.png") << "not a png";
  ExpectRefused(dir, {(dir / "frame1_mask.png").string()});
}

}  // namespace
}  // namespace dbp
