// The `dbp` command: plans grasps on a depth image from files and prints or writes the result.
//
//   dbp plan --depth FILE --intrinsics FILE [--depth-scale S] [--roi u0,v0,u1,v1] [--mask FILE]
//            [--background FILE] [--method dbp|dbp+|pca|random|ann] [--model FILE.dbpann]
//            [--config FILE.yaml] [--seed N]
//            [--top N] [--json FILE|-] [--overlay FILE.png] [--debug-dir DIR]
//   dbp config --print-defaults | --config FILE.yaml
//   dbp --version
//
// Exit codes: 0 a grasp was found, 3 no grasp (the reason goes to stderr), 2 bad input or usage
// (the message names the file or option and the value), 1 an internal error (a bug).
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include "dbp/ann.h"
#include "dbp/config.h"
#include "dbp/io.h"
#include "dbp/json.h"
#include "dbp/overlay.h"
#include "dbp/planner.h"

#ifndef DBP_VERSION
#define DBP_VERSION "unknown"
#endif
#ifndef DBP_DEFAULT_ANN_MODEL
#define DBP_DEFAULT_ANN_MODEL "fixtures/models/ann-v1.dbpann"
#endif

namespace {

constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;
constexpr int kExitNoGrasp = 3;

// Bad input or usage: reported on stderr, exit code 2.
class UsageError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

struct PlanArgs {
  std::string depth;
  std::string intrinsics;
  double depth_scale = 0.001;
  std::string roi;
  std::string mask;
  std::string background;
  std::string avoid;
  std::string method;
  std::string model;
  std::string config;
  std::string seed;
  int top = 5;
  std::string json;
  std::string overlay;
  std::string debug_dir;
  bool method_given = false;
  bool seed_given = false;
};

std::string Number(double value) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), value);
  return std::string(buf, r.ptr);
}

std::string SizeText(const cv::Mat& image) {
  return std::to_string(image.cols) + "x" + std::to_string(image.rows);
}

cv::Rect ParseRoi(const std::string& text, int width, int height) {
  std::vector<int> values;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string part =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    int value = 0;
    const auto r = std::from_chars(part.data(), part.data() + part.size(), value);
    if (part.empty() || r.ec != std::errc() || r.ptr != part.data() + part.size()) {
      throw UsageError("--roi: expected u0,v0,u1,v1 (four integers, pixels), got '" + text + "'");
    }
    values.push_back(value);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (values.size() != 4) {
    throw UsageError("--roi: expected u0,v0,u1,v1 (four integers, pixels), got '" + text + "'");
  }
  const int u0 = values[0], v0 = values[1], u1 = values[2], v1 = values[3];
  if (!(0 <= u0 && u0 < u1 && u1 <= width && 0 <= v0 && v0 < v1 && v1 <= height)) {
    throw UsageError("--roi " + text + ": must satisfy 0 <= u0 < u1 <= " + std::to_string(width) +
                     " and 0 <= v0 < v1 <= " + std::to_string(height) + " (the depth image is " +
                     std::to_string(width) + "x" + std::to_string(height) + ")");
  }
  return cv::Rect(u0, v0, u1 - u0, v1 - v0);
}

// The kept pixels as a CV_8UC1 mask (255 = kept) and the clusters as a 16-bit label image
// (0 = not kept or noise, 1 + cluster id otherwise, saturated at 65535).
cv::Mat KeptMask(const dbp::PlanResult& result, cv::Size size) {
  cv::Mat mask(size, CV_8UC1, cv::Scalar(0));
  for (const cv::Point& p : result.diagnostics.kept.pixels) {
    if (p.x >= 0 && p.y >= 0 && p.x < size.width && p.y < size.height) mask.at<uint8_t>(p) = 255;
  }
  return mask;
}

cv::Mat Labels16(const dbp::PlanResult& result, cv::Size size) {
  cv::Mat labels(size, CV_16UC1, cv::Scalar(0));
  const cv::Mat& l = result.diagnostics.labels;
  if (l.empty()) return labels;
  if (l.size() != size || l.type() != CV_32SC1) {
    throw std::logic_error("diagnostics.labels is " + cv::typeToString(l.type()) + " " +
                           SizeText(l) + ", expected CV_32SC1 of the depth image's size");
  }
  for (int v = 0; v < size.height; ++v) {
    for (int u = 0; u < size.width; ++u) {
      const int id = l.at<int32_t>(v, u);
      labels.at<uint16_t>(v, u) = id < 0 ? 0 : static_cast<uint16_t>(std::min(id + 1, 65535));
    }
  }
  return labels;
}

std::string CandidatesCsv(const dbp::PlanResult& result) {
  std::ostringstream os;
  os << "cluster_id,angle_index,u,v,angle_deg,x_l_px,p1,p2,p3,h1,h2,h3,x1,x2,x3,d_p,d_h,x_d,w_c,"
        "e\n";
  for (const dbp::ScoredCandidate& s : result.diagnostics.candidates) {
    const dbp::CostTerms& t = s.terms;
    os << s.candidate.cluster_id << ',' << s.candidate.angle_index << ','
       << Number(s.candidate.center_px.x) << ',' << Number(s.candidate.center_px.y) << ','
       << Number(s.candidate.angle_deg) << ',' << Number(s.x_l_px);
    for (const double* group : {t.p, t.h, t.x}) {
      for (int i = 0; i < 3; ++i) os << ',' << Number(group[i]);
    }
    os << ',' << Number(t.d_p) << ',' << Number(t.d_h) << ',' << Number(t.x_d) << ','
       << Number(t.w_c) << ',' << Number(t.e) << '\n';
  }
  return os.str();
}

void WriteDebugDir(const std::string& dir, const cv::Mat& depth_m, const dbp::PlanResult& result,
                   dbp::Method method) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) {
    throw dbp::IoError(dir + ": cannot create the debug directory" +
                       (ec ? " (" + ec.message() + ")" : std::string(" (a file is in the way)")));
  }
  const fs::path d(dir);
  dbp::SavePng((d / "kept.png").string(), KeptMask(result, depth_m.size()));
  dbp::SavePng((d / "labels.png").string(), Labels16(result, depth_m.size()));
  if (!result.diagnostics.ddi_m.empty()) {
    dbp::SaveNpy((d / "ddi.npy").string(), result.diagnostics.ddi_m);
  }
  if (method == dbp::Method::kDbp || method == dbp::Method::kDbpPlus) {
    dbp::WriteFileBytes((d / "candidates.csv").string(), CandidatesCsv(result));
  }
  dbp::SaveNpy((d / "depth.npy").string(), depth_m);
}

std::string Fixed(double value, int decimals) {
  if (!std::isfinite(value)) return Number(value);
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(decimals);
  os << value;
  return os.str();
}

// Four significant digits, for values spanning orders of magnitude (the cost e).
std::string Significant(double value) {
  if (!std::isfinite(value)) return Number(value);
  std::ostringstream os;
  os.precision(4);
  os << value;
  return os.str();
}

std::string Pad(const std::string& s, std::size_t width) {
  return s.size() >= width ? s : std::string(width - s.size(), ' ') + s;
}

void PrintTable(std::ostream& out, const dbp::PlanResult& result, std::size_t total_grasps,
                dbp::Method method) {
  out << "dbp plan (" << dbp::ToString(method) << "): ";
  if (result.status == dbp::PlanStatus::kOk) {
    out << "top " << result.grasps.size() << " of " << total_grasps << " grasps\n";
    if (!result.message.empty()) out << "note: " << result.message << "\n";  // e.g. best effort
    out << "rank       u       v  angle_deg  width_mm  reach_m          e      d_p      d_h"
           "      w_c      x_d\n";
    for (std::size_t i = 0; i < result.grasps.size(); ++i) {
      const dbp::Grasp& g = result.grasps[i];
      const dbp::CostTerms& t = g.terms;
      out << Pad(std::to_string(i), 4) << Pad(Fixed(g.center_px.x, 1), 8)
          << Pad(Fixed(g.center_px.y, 1), 8) << Pad(Fixed(g.angle_deg, 1), 11)
          << Pad(Fixed(g.width_m * 1000.0, 1), 10) << Pad(Fixed(g.reach_depth_m, 3), 9);
      if (method == dbp::Method::kDbp || method == dbp::Method::kDbpPlus) {
        out << Pad(Significant(t.e), 11) << Pad(Fixed(t.d_p, 4), 9) << Pad(Fixed(t.d_h, 4), 9)
            << Pad(Fixed(t.w_c, 4), 9) << Pad(Fixed(t.x_d, 1), 9) << '\n';
      } else {
        out << Pad("-", 11) << Pad("-", 9) << Pad("-", 9) << Pad("-", 9) << Pad("-", 9) << '\n';
      }
    }
  } else {
    out << "no grasp: " << result.message << '\n';
  }
  // Pipeline order first, then anything else, "total" last.
  static const char* const kOrder[] = {"filter", "dbscan",   "regions",   "candidates", "ddi",
                                       "evaluate", "footprint", "angles", "refine"};
  std::vector<std::string> stages(std::begin(kOrder), std::end(kOrder));
  for (const auto& entry : result.timing_ms) {
    if (entry.first != "total" &&
        std::find(stages.begin(), stages.end(), entry.first) == stages.end()) {
      stages.push_back(entry.first);
    }
  }
  stages.push_back("total");
  out << "timing [ms]:";
  for (const std::string& stage : stages) {
    const auto it = result.timing_ms.find(stage);
    if (it != result.timing_ms.end()) out << "  " << stage << " " << Fixed(it->second, 2);
  }
  out << '\n';
}

int RunPlan(const PlanArgs& args) {
  if (!(args.depth_scale > 0.0) || !std::isfinite(args.depth_scale)) {
    throw UsageError("--depth-scale: expected a finite number > 0 [m per unit], got " +
                     Number(args.depth_scale));
  }
  if (args.top < 1)
    throw UsageError("--top: expected an integer >= 1, got " + std::to_string(args.top));

  dbp::PlannerOptions options;
  if (!args.config.empty()) options = dbp::LoadPlannerConfig(args.config);
  if (args.method_given) options.method = dbp::ParseMethod(args.method, "--method");
  if (args.seed_given) {
    const char* end = args.seed.data() + args.seed.size();
    const auto r = std::from_chars(args.seed.data(), end, options.seed);
    if (args.seed.empty() || r.ec != std::errc() || r.ptr != end) {
      throw UsageError("--seed: expected an integer in [0, 2^64 - 1], got '" + args.seed + "'");
    }
  }
  if (!args.model.empty() && options.method != dbp::Method::kAnn) {
    throw UsageError("--model: only method ann reads a model (the method is " +
                     std::string(dbp::ToString(options.method)) + ")");
  }
  if (options.method == dbp::Method::kAnn) {
    options.ann.model = dbp::LoadAnnModel(args.model.empty() ? DBP_DEFAULT_ANN_MODEL : args.model);
  }
  options.Validate();

  dbp::PlanInput input;
  input.depth_m = dbp::LoadDepth(args.depth, args.depth_scale);
  input.intrinsics = dbp::LoadIntrinsics(args.intrinsics);
  const int width = input.depth_m.cols, height = input.depth_m.rows;
  if (input.intrinsics.width != 0 &&
      (input.intrinsics.width != width || input.intrinsics.height != height)) {
    throw UsageError(args.depth + " is " + SizeText(input.depth_m) + " but " + args.intrinsics +
                     " is for a " + std::to_string(input.intrinsics.width) + "x" +
                     std::to_string(input.intrinsics.height) + " image");
  }
  if (!args.roi.empty()) input.workspace.roi = ParseRoi(args.roi, width, height);
  if (!args.mask.empty()) {
    input.workspace.mask = dbp::LoadMask(args.mask);
    if (input.workspace.mask.size() != input.depth_m.size()) {
      throw UsageError(args.mask + " is " + SizeText(input.workspace.mask) +
                       " but the depth image " + args.depth + " is " + SizeText(input.depth_m));
    }
  }
  if (!args.background.empty()) {
    input.background_m = dbp::LoadDepth(args.background, args.depth_scale);
    if (input.background_m.size() != input.depth_m.size()) {
      throw UsageError(args.background + " is " + SizeText(input.background_m) +
                       " but the depth image " + args.depth + " is " + SizeText(input.depth_m));
    }
  }

  if (!args.avoid.empty()) input.avoid = dbp::LoadAvoidPlaces(args.avoid);

  const dbp::PlanResult full = dbp::Plan(input, options);
  dbp::PlanResult top = full;
  if (top.grasps.size() > static_cast<std::size_t>(args.top)) top.grasps.resize(args.top);

  if (!args.debug_dir.empty()) WriteDebugDir(args.debug_dir, input.depth_m, full, options.method);
  if (!args.overlay.empty()) {
    dbp::OverlayOptions overlay_options;
    overlay_options.top_n = args.top;
    dbp::SavePng(args.overlay,
                 dbp::DrawOverlay(input.depth_m, input.intrinsics, top, overlay_options));
  }
  if (!args.json.empty()) {
    const std::string text = dbp::ToJson(top, options.method).dump(2) + "\n";
    if (args.json == "-") {
      std::cout << text << std::flush;
    } else {
      dbp::WriteFileBytes(args.json, text);
    }
  } else {
    PrintTable(std::cout, top, full.grasps.size(), options.method);
  }
  if (full.status != dbp::PlanStatus::kOk || full.grasps.empty()) {
    std::cerr << "dbp: no grasp: " << full.message << '\n';
    return kExitNoGrasp;
  }
  return kExitOk;
}

int RunConfig(bool print_defaults, const std::string& config) {
  if (print_defaults && !config.empty()) {
    throw UsageError("config: give either --print-defaults or --config FILE, not both");
  }
  if (print_defaults) {
    std::cout << dbp::ToYaml(dbp::PlannerOptions());
  } else if (!config.empty()) {
    std::cout << dbp::ToYaml(dbp::LoadPlannerConfig(config));
  } else {
    throw UsageError("config: nothing to do, give --print-defaults or --config FILE");
  }
  return kExitOk;
}

int Main(int argc, char** argv) {
  CLI::App app{"DBP: depth-difference-image bin-picking grasp planner (Jo & Song 2020)", "dbp"};
  app.set_version_flag("--version", std::string("dbp ") + DBP_VERSION);
  app.require_subcommand(1);
  // A repeated option takes its last value, so a script can append overrides.
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.footer(
      "Exit codes: 0 grasp found, 3 no grasp (reason on stderr), 2 bad input or usage, "
      "1 internal error.");

  PlanArgs args;
  CLI::App* plan = app.add_subcommand("plan", "Plan grasps on one depth image");
  plan->add_option("--depth", args.depth, "Depth image: 16-bit PNG or NPY (detected by content)")
      ->required();
  plan->add_option("--intrinsics", args.intrinsics,
                   "Camera intrinsics: 3x3 K text file or JSON {fx, fy, cx, cy[, width, height]}")
      ->required();
  plan->add_option("--depth-scale", args.depth_scale,
                   "Metres per unit of 16-bit depth (PNG, uint16 NPY); the ARC frames use 0.0001")
      ->capture_default_str();
  plan->add_option("--roi", args.roi, "Workspace rectangle u0,v0,u1,v1 [px], u1 and v1 exclusive");
  plan->add_option("--mask", args.mask, "Workspace mask PNG (non-zero = inside), depth's size");
  plan->add_option("--background", args.background,
                   "Depth image of the empty bin (same format and scale), for the depth filter");
  plan->add_option("--avoid", args.avoid,
                   "Places to avoid, JSON {\"places\": [{\"p_C_m\": [x, y, z], \"radius_m\": r}]} "
                   "(camera frame; dbp-sim's {avoid}): no grasp point within them");
  CLI::Option* method =
      plan->add_option("--method", args.method,
                       "dbp, dbp+ (DBP with a gripper footprint check), pca, random or ann "
                       "(the ANN baseline; needs a build with DBP_BUILD_ANN) (overrides the "
                       "config)");
  plan->add_option("--model", args.model,
                   "ANN model file (method ann; default: the shipped " DBP_DEFAULT_ANN_MODEL ")");
  plan->add_option("--config", args.config, "YAML planner options (dbp config --print-defaults)");
  CLI::Option* seed =
      plan->add_option("--seed", args.seed, "Seed of the random baseline (overrides the config)");
  plan->add_option("--top", args.top, "Grasps reported in the table, the JSON and the overlay")
      ->capture_default_str();
  plan->add_option("--json", args.json, "Write the result as JSON to FILE, or to stdout with '-'");
  plan->add_option("--overlay", args.overlay, "Write a picture of the plan (PNG)");
  plan->add_option("--debug-dir", args.debug_dir,
                   "Write kept.png, labels.png, ddi.npy, candidates.csv and depth.npy here");

  CLI::App* config = app.add_subcommand("config", "Print planner options as YAML");
  bool print_defaults = false;
  std::string config_file;
  config->add_flag("--print-defaults", print_defaults, "Print the default options");
  config->add_option("--config", config_file, "Print the options a YAML file gives (validated)");

  if (argc >= 2 && argv[1][0] != '-' && std::string(argv[1]) != "plan" &&
      std::string(argv[1]) != "config") {
    throw UsageError(std::string("unknown command '") + argv[1] + "' (expected plan or config)");
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // help and version to stdout, errors to stderr
    return code == 0 ? kExitOk : kExitBadInput;
  }
  args.method_given = method->count() > 0;
  args.seed_given = seed->count() > 0;
  if (plan->parsed()) return RunPlan(args);
  return RunConfig(print_defaults, config_file);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Main(argc, argv);
  } catch (const dbp::IoError& e) {
    std::cerr << "dbp: error: " << e.what() << '\n';
    return kExitBadInput;
  } catch (const std::invalid_argument& e) {
    std::cerr << "dbp: error: " << e.what() << '\n';
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "dbp: internal error: " << e.what() << '\n';
    return kExitInternal;
  } catch (...) {
    std::cerr << "dbp: internal error: unknown exception\n";
    return kExitInternal;
  }
}
