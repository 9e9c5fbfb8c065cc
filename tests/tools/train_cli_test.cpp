// The dbp-train command line: a short run on a tiny dataset, and bad input. Built only with
// DBP_BUILD_ANN.
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "dbp/ann.h"
#include "dbp/ann_dataset.h"
#include "fixture.h"

namespace dbp {
namespace {

namespace fs = std::filesystem;

// The test's directory (made afresh once).
const fs::path& Dir() {
  static const fs::path dir = test::TempDir("train_cli_test");
  return dir;
}

// Runs dbp-train with `args` (a shell fragment), returning the exit code; stderr goes to `err`.
int Train(const std::string& args, std::string* err) {
  const fs::path log = Dir() / "stderr.txt";
  const std::string command = std::string(DBP_TRAIN_PATH) + " " + args + " > /dev/null 2> " + log.string();
  const int status = std::system(command.c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  if (err) *err = ss.str();
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(TrainCli, WritesTheModelItsRecordAndTheLossCurve) {
  const fs::path& dir = Dir();
  const fs::path data = dir / "data";
  fs::remove_all(data);
  AnnDatasetWriter w(data.string(), 64, 48);
  for (int i = 0; i < 2; ++i) {
    AnnSample s;
    s.name = "f" + std::to_string(i);
    s.depth_m = test::FlatDepth(64, 48, 0.8f);
    test::AddBoxTop(s.depth_m, 20, 10, 40, 30, 0.75f);
    s.labels = DrawAnnLabels(64, 48, {{{30.0, 20.0}, 0.0, 24.0, 0.03}});
    w.Add(s);
  }
  w.Finish();
  const fs::path model = dir / "tiny.dbpann";
  std::string err;
  ASSERT_EQ(Train("--data " + data.string() + " --out " + model.string() +
                      " --steps 6 --batch 2 --crop 32 --seed 4 --threads 1 --progress none",
                  &err),
            0)
      << err;
  const nlohmann::json info = nlohmann::json::parse(ReadAnnModelInfo(model.string()));
  EXPECT_EQ(info.at("seed"), 4);
  EXPECT_EQ(info.at("frames"), 2);
  EXPECT_EQ(info.at("steps"), 6);
  EXPECT_GT(info.at("final_losses").at("total").get<double>(), 0.0);
  EXPECT_NE(info.at("command").get<std::string>().find("--seed 4"), std::string::npos);
  EXPECT_TRUE(fs::file_size(dir / "tiny.png") > 1000);
  EXPECT_TRUE(fs::exists(dir / "tiny.csv"));
  EXPECT_EQ(LoadAnnModel(model.string())->ParameterCount(), 42740);

  EXPECT_EQ(Train("--data " + (dir / "none").string() + " --out " + model.string(), &err), 2);
  EXPECT_NE(err.find((dir / "none").string()), std::string::npos) << err;
  EXPECT_EQ(Train("--data " + data.string() + " --out " + model.string() + " --crop 40", &err), 2);
  EXPECT_NE(err.find("crop_px"), std::string::npos) << err;
}

}  // namespace
}  // namespace dbp
