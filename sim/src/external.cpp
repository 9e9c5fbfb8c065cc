#include "dbp/sim/external.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include "dbp/config.h"
#include "dbp/io.h"
#include "dbp/json.h"

extern char** environ;

namespace dbp::sim {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// The per-attempt seeds of RunRound (round.cpp), reproduced so that an external planner sees the
// same noise and gets the same planner seed as the built-in one. SplitMix64 finaliser.
uint64_t Mix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

uint64_t AttemptSeed(uint64_t round_seed, int attempt, uint64_t stream) {
  return Mix(Mix(round_seed ^ (stream * 0xD1B54A32D192ED03ull)) + static_cast<uint64_t>(attempt));
}

bool Uses(const std::string& command, const char* name) {
  return command.find(std::string("{") + name + "}") != std::string::npos;
}

// The last `max_chars` characters of a text file, on one line (empty if unreadable).
std::string Tail(const fs::path& path, std::size_t max_chars = 400) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  if (text.size() > max_chars) text = "..." + text.substr(text.size() - max_chars);
  for (char& c : text) {
    if (c == '\n' || c == '\r' || c == '\t') c = ' ';
  }
  return text;
}

// A temporary directory that is deleted when it goes out of scope (unless kept).
class TempDir {
 public:
  TempDir(const std::string& base, bool keep) : keep_(keep) {
    std::string root = base;
    if (root.empty()) {
      const char* tmp = std::getenv("TMPDIR");
      root = tmp && *tmp ? tmp : "/tmp";
    }
    std::string pattern = (fs::path(root) / "dbp-sim-XXXXXX").string();
    std::vector<char> buffer(pattern.begin(), pattern.end());
    buffer.push_back('\0');
    if (!mkdtemp(buffer.data())) {
      throw std::runtime_error("external.work_dir: cannot make a temporary directory in '" + root +
                               "': " + std::strerror(errno));
    }
    path_ = buffer.data();
  }
  ~TempDir() {
    if (keep_) return;
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
  bool keep_;
};

// What became of a child process.
struct ChildStatus {
  bool timed_out = false;
  int wait_status = 0;
  std::string spawn_error;  // posix_spawn failed
  std::string oversized;    // the watched file that passed the size cap (then it was killed)
};

// The first of `paths` larger than `max_bytes`, or "".
std::string Oversized(const std::vector<fs::path>& paths, int64_t max_bytes) {
  for (const fs::path& p : paths) {
    struct stat st;
    if (::stat(p.c_str(), &st) == 0 && st.st_size > max_bytes) return p.filename().string();
  }
  return "";
}

// Runs `command` with /bin/sh in its own process group, stdin from /dev/null and stdout/stderr
// into files; kills the whole group when it runs longer than timeout_s or one of `watched`
// grows past max_bytes.
ChildStatus RunShell(const std::string& command, const fs::path& stdout_path,
                     const fs::path& stderr_path, double timeout_s,
                     const std::vector<fs::path>& watched, int64_t max_bytes) {
  ChildStatus result;
  posix_spawn_file_actions_t actions;
  posix_spawnattr_t attr;
  posix_spawn_file_actions_init(&actions);
  posix_spawnattr_init(&attr);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  posix_spawn_file_actions_addopen(&actions, 2, stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  // A group of its own, so that a time-out kills everything the command started; default signal
  // dispositions and an empty mask, whatever the sweep's threads had.
  sigset_t defaults, empty;
  sigemptyset(&defaults);
  for (int s : {SIGPIPE, SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGCHLD, SIGALRM})
    sigaddset(&defaults, s);
  sigemptyset(&empty);
  posix_spawnattr_setsigdefault(&attr, &defaults);
  posix_spawnattr_setsigmask(&attr, &empty);
  posix_spawnattr_setpgroup(&attr, 0);
  posix_spawnattr_setflags(&attr,
                           POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETSIGMASK);
  std::string sh = "/bin/sh", dash_c = "-c", cmd = command;
  char* argv[] = {sh.data(), dash_c.data(), cmd.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, "/bin/sh", &actions, &attr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) {
    result.spawn_error = std::strerror(rc);
    return result;
  }

  // Poll with a growing sleep (0.2 ms .. 5 ms): a planner call takes tens of milliseconds.
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(timeout_s));
  auto pause = std::chrono::microseconds(200);
  while (true) {
    const pid_t done = waitpid(pid, &result.wait_status, WNOHANG);
    if (done == pid) return result;
    if (done < 0 && errno != EINTR) {
      result.spawn_error = std::string("waitpid failed: ") + std::strerror(errno);
      kill(-pid, SIGKILL);
      return result;
    }
    result.oversized = Oversized(watched, max_bytes);
    const bool late = Clock::now() >= deadline;
    if (late || !result.oversized.empty()) {
      result.timed_out = late && result.oversized.empty();
      kill(-pid, SIGKILL);
      while (waitpid(pid, &result.wait_status, 0) < 0 && errno == EINTR) {
      }
      return result;
    }
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::microseconds(5000));
  }
}

ExternalPlanResult Fail(PlannerFailure failure, std::string reason) {
  ExternalPlanResult r;
  r.failure = failure;
  r.reason = std::move(reason);
  return r;
}

// An angle as a line's direction in [0, 180) degrees.
double LineAngleDeg(double degrees) {
  double a = std::fmod(degrees, 180.0);
  if (a < 0.0) a += 180.0;
  return a >= 180.0 ? 0.0 : a;
}

std::string Fixed(double v, int decimals) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(decimals);
  s << v;
  return s.str();
}

// At most `max_listed` problems joined with "; ", and how many more there were.
std::string JoinProblems(const std::vector<std::string>& problems, std::size_t max_listed = 4) {
  std::string out;
  for (std::size_t i = 0; i < problems.size() && i < max_listed; ++i) {
    out += (i ? "; " : "") + problems[i];
  }
  if (problems.size() > max_listed) {
    out += "; and " + std::to_string(problems.size() - max_listed) + " more";
  }
  return out;
}

}  // namespace

std::vector<std::string> GraspConsistencyProblems(const Grasp& g, const Intrinsics& k,
                                                  const std::string& path) {
  std::vector<std::string> problems;
  const std::string at = path.empty() ? "" : path + ".";
  if (!(g.reach_depth_m > 0.0)) {
    problems.push_back(at + "reach_depth_m: expected > 0 m (in front of the camera), got " +
                       Num(g.reach_depth_m));
  }
  if (!(g.width_m > 0.0)) {
    problems.push_back(at + "width_m: expected > 0 m, got " + Num(g.width_m));
  }
  // The closing axis x_G is R_CG's first column; its direction on the image plane must be the
  // line angle_deg gives (from +u towards +v).
  const Eigen::Vector2d axis(g.R_CG(0, 0), g.R_CG(1, 0));
  if (axis.norm() < 1e-3) {
    problems.push_back(at + "rotation: the closing axis x_G (first column) " +
                       "has no component in the image plane; expected (cos angle_deg, " +
                       "sin angle_deg, 0)");
  } else {
    const double axis_deg = LineAngleDeg(std::atan2(axis.y(), axis.x()) * 180.0 / M_PI);
    const double given_deg = LineAngleDeg(g.angle_deg);
    double apart = std::abs(axis_deg - given_deg);
    apart = std::min(apart, 180.0 - apart);
    if (apart > kAnswerAngleToleranceDeg) {
      const double transposed_deg = LineAngleDeg(std::atan2(g.R_CG(0, 1), g.R_CG(0, 0)) *
                                                 180.0 / M_PI);
      double transposed_apart = std::abs(transposed_deg - given_deg);
      transposed_apart = std::min(transposed_apart, 180.0 - transposed_apart);
      problems.push_back(
          at + "angle_deg: " + Num(g.angle_deg) + " but rotation's closing axis x_G (its first " +
          "column) lies at " + Fixed(axis_deg, 2) + " degrees: " + Fixed(apart, 2) +
          " degrees apart, tolerance " + Num(kAnswerAngleToleranceDeg) +
          (transposed_apart <= kAnswerAngleToleranceDeg
               ? " (the rotation's first row matches angle_deg: is it transposed? rotation is "
                 "R_CG by rows, its columns are the gripper axes in the camera frame)"
               : ""));
    }
  }
  if (g.reach_depth_m > 0.0) {
    const Eigen::Vector3d expected = BackProject(k, g.center_px, g.reach_depth_m);
    const double lateral = (g.p_CG.head<2>() - expected.head<2>()).norm();
    if (lateral > kAnswerLateralToleranceM) {
      problems.push_back(at + "position_m: [" + Num(g.p_CG.x()) + ", " + Num(g.p_CG.y()) + ", " +
                         Num(g.p_CG.z()) + "] is " + Fixed(lateral * 1000.0, 1) +
                         " mm across the optical axis from center_px back-projected at "
                         "reach_depth_m ([" + Fixed(expected.x(), 4) + ", " +
                         Fixed(expected.y(), 4) + ", " + Fixed(expected.z(), 4) +
                         "]), tolerance " + Num(kAnswerLateralToleranceM * 1000.0) + " mm");
    }
    const double along = std::abs(g.p_CG.z() - g.reach_depth_m);
    if (along > kAnswerDepthToleranceM) {
      problems.push_back(at + "position_m: z = " + Num(g.p_CG.z()) + " m but reach_depth_m = " +
                         Num(g.reach_depth_m) + " m: " + Fixed(along * 1000.0, 1) +
                         " mm apart, tolerance " + Num(kAnswerDepthToleranceM * 1000.0) + " mm");
    }
  }
  return problems;
}

namespace {

// At most kMaxPlanJsonProblems, like the schema's (an answer may list a million grasps).
void AppendConsistencyProblems(const PlanResult& plan, const Intrinsics& intrinsics,
                               std::vector<std::string>* problems) {
  for (std::size_t i = 0; i < plan.grasps.size(); ++i) {
    if (problems->size() >= kMaxPlanJsonProblems) {
      problems->push_back("(further problems not listed)");
      return;
    }
    for (std::string& p : GraspConsistencyProblems(plan.grasps[i], intrinsics,
                                                    "grasps[" + std::to_string(i) + "]")) {
      problems->push_back(std::move(p));
    }
  }
}

}  // namespace

PlanResult CheckPlannerAnswer(const nlohmann::json& document, const Intrinsics& intrinsics,
                              std::vector<std::string>* problems) {
  const std::size_t before = problems->size();
  PlanResult plan = PlanResultFromJson(document, problems);
  if (problems->size() == before) AppendConsistencyProblems(plan, intrinsics, problems);
  return plan;
}

void ExternalOptions::Validate() const {
  if (!(timeout_s > 0.0) || !(timeout_s <= 86400.0)) {
    throw std::invalid_argument("external.timeout_s must be in (0, 86400] s, got " +
                                Num(timeout_s));
  }
  if (max_output_bytes < 1024 || max_output_bytes > (int64_t{1} << 40)) {
    throw std::invalid_argument("external.max_output_bytes must be in [1024, 2^40], got " +
                                std::to_string(max_output_bytes));
  }
  if (!work_dir.empty() && !fs::is_directory(work_dir)) {
    throw std::invalid_argument("external.work_dir: '" + work_dir + "' is not a directory");
  }
}

const char* ToString(PlannerFailure failure) {
  switch (failure) {
    case PlannerFailure::kNone:
      return "none";
    case PlannerFailure::kTimeout:
      return "planner_timeout";
    case PlannerFailure::kExit:
      return "planner_error";
    case PlannerFailure::kBadOutput:
      return "planner_bad_output";
  }
  return "unknown";
}

void ValidateExternalCommand(const std::string& command, const std::string& field) {
  if (command.find_first_not_of(" \t\r\n") == std::string::npos) {
    throw std::invalid_argument(field +
                                ": external: needs a COMMAND, e.g. external:'my_planner "
                                "--depth {depth} --out {out}'");
  }
  if (!Uses(command, "out")) {
    throw std::invalid_argument(field + ": external command '" + command +
                                "' has no {out} (where the planner writes its JSON answer)");
  }
  if (!Uses(command, "depth") && !Uses(command, "depth_npy")) {
    throw std::invalid_argument(field + ": external command '" + command +
                                "' has neither {depth} nor {depth_npy} (the depth image)");
  }
}

std::string SubstitutePlaceholders(const std::string& command,
                                   const std::map<std::string, std::string>& values) {
  std::string out;
  out.reserve(command.size() + 256);
  std::size_t i = 0;
  while (i < command.size()) {
    if (command[i] == '{') {
      const std::size_t close = command.find('}', i + 1);
      if (close != std::string::npos) {
        const auto it = values.find(command.substr(i + 1, close - i - 1));
        if (it != values.end()) {
          out += it->second;
          i = close + 1;
          continue;
        }
      }
    }
    out += command[i++];
  }
  return out;
}

std::string ShellQuote(const std::string& text) {
  std::string q = "'";
  for (char c : text) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

ExternalPlanResult RunExternalPlanner(const std::string& command, const ExternalPlanInput& input,
                                      const ExternalOptions& options) {
  ValidateExternalCommand(command, "external command");
  options.Validate();
  const auto t0 = Clock::now();
  const TempDir dir(options.work_dir, options.keep_files);
  const fs::path& d = dir.path();

  std::map<std::string, std::string> values;
  auto file = [&](const char* name, const char* file_name) {
    const std::string path = (d / file_name).string();
    values[name] = ShellQuote(path);
    return path;
  };
  try {
    if (Uses(command, "depth")) SaveDepthPng(file("depth", "depth.png"), input.depth_m, 0.001);
    if (Uses(command, "depth_npy")) SaveNpy(file("depth_npy", "depth.npy"), input.depth_m);
    if (Uses(command, "intrinsics")) {
      SaveIntrinsicsJson(file("intrinsics", "intrinsics.json"), input.intrinsics);
    }
    if (Uses(command, "mask") && !input.mask.empty()) SavePng(file("mask", "mask.png"), input.mask);
    if (!input.background_m.empty()) {
      if (Uses(command, "background")) {
        SaveDepthPng(file("background", "background.png"), input.background_m, 0.001);
      }
      if (Uses(command, "background_npy")) {
        SaveNpy(file("background_npy", "background.npy"), input.background_m);
      }
    }
    if (Uses(command, "config")) {
      WriteFileBytes(file("config", "config.yaml"), input.config_yaml);
    }
    if (Uses(command, "avoid")) SaveAvoidPlaces(file("avoid", "avoid.json"), input.avoid);
  } catch (const IoError& e) {
    throw std::runtime_error(std::string("external planner input: ") + e.what());
  }
  values["seed"] = std::to_string(input.seed);
  const fs::path out_path = d / "plan.json";
  values["out"] = ShellQuote(out_path.string());
  const std::string shell_command = SubstitutePlaceholders(command, values);

  const ChildStatus child =
      RunShell(shell_command, d / "stdout.txt", d / "stderr.txt", options.timeout_s,
               {out_path, d / "stdout.txt", d / "stderr.txt"}, options.max_output_bytes);
  auto finish = [&](ExternalPlanResult r) {
    r.wall_ms = MsSince(t0);
    r.shell_command = shell_command;
    return r;
  };
  if (!child.oversized.empty()) {
    const std::string what = child.oversized == "plan.json" ? "{out}" : child.oversized;
    return finish(Fail(PlannerFailure::kBadOutput,
                       "the planner wrote more than " + std::to_string(options.max_output_bytes) +
                           " bytes to " + what +
                           " (external.max_output_bytes) and was killed (with its process "
                           "group)"));
  }
  if (!child.spawn_error.empty()) {
    return finish(Fail(PlannerFailure::kExit, "could not run /bin/sh: " + child.spawn_error));
  }
  if (child.timed_out) {
    return finish(Fail(PlannerFailure::kTimeout, "the planner ran longer than the time-out of " +
                                                     Num(options.timeout_s) +
                                                     " s and was killed (with its process group)"));
  }
  const std::string err = Tail(d / "stderr.txt");
  const std::string err_note = err.empty() ? "" : "; stderr: " + err;
  if (WIFSIGNALED(child.wait_status)) {
    return finish(Fail(PlannerFailure::kExit, "the planner was killed by signal " +
                                                  std::to_string(WTERMSIG(child.wait_status)) +
                                                  err_note));
  }
  const int code = WIFEXITED(child.wait_status) ? WEXITSTATUS(child.wait_status) : -1;
  if (code != 0 && code != 3) {
    return finish(Fail(PlannerFailure::kExit,
                       "the planner exited with status " + std::to_string(code) + err_note));
  }

  std::ifstream in(out_path, std::ios::binary);
  if (!in) {
    return finish(Fail(code == 3 ? PlannerFailure::kExit : PlannerFailure::kBadOutput,
                       "the planner exited with status " + std::to_string(code) +
                           " but wrote no {out} file" + err_note));
  }
  std::error_code size_error;
  const auto out_bytes = fs::file_size(out_path, size_error);
  if (!size_error && out_bytes > static_cast<uintmax_t>(options.max_output_bytes)) {
    return finish(Fail(PlannerFailure::kBadOutput,
                       "{out} has " + std::to_string(out_bytes) + " bytes, more than " +
                           std::to_string(options.max_output_bytes) +
                           " (external.max_output_bytes)"));
  }
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ExternalPlanResult result;
  nlohmann::json document;
  try {
    document = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return finish(Fail(PlannerFailure::kBadOutput, std::string("{out} is not JSON: ") + e.what()));
  }
  std::vector<std::string> problems;
  result.plan = PlanResultFromJson(document, &problems);
  if (!problems.empty()) {
    ExternalPlanResult bad =
        Fail(PlannerFailure::kBadOutput, "{out} is not a plan result: " + JoinProblems(problems));
    bad.problems = std::move(problems);
    return finish(std::move(bad));
  }
  AppendConsistencyProblems(result.plan, input.intrinsics, &problems);
  if (!problems.empty()) {
    ExternalPlanResult bad = Fail(PlannerFailure::kBadOutput,
                                  "{out} is not consistent: " + JoinProblems(problems));
    bad.problems = std::move(problems);
    return finish(std::move(bad));
  }
  const bool no_grasp = result.plan.status != PlanStatus::kOk || result.plan.grasps.empty();
  if (code == 3 && !no_grasp) {
    return finish(Fail(PlannerFailure::kExit,
                       "the planner exited with status 3 (no grasp) but {out} lists grasps"));
  }
  return finish(std::move(result));
}

namespace {

bool IsNoisy(const NoiseOptions& noise) {
  return !noise.models.empty() &&
         !(noise.models.size() == 1 && noise.models[0] == NoiseModel::kNone);
}

}  // namespace

cv::Mat RenderBackground(const World& world, const RoundOptions& options) {
  if (!options.use_background) return cv::Mat();
  Scene empty = world.scene();
  empty.objects.clear();
  World bare(std::move(empty));
  return bare.Render().depth_m;
}

Frame RenderAttemptFrame(World& world, const RoundOptions& options, uint64_t seed, int index) {
  Frame frame = world.Render();
  if (IsNoisy(options.noise)) {
    frame.depth_m = ApplyNoise(frame.depth_m, options.noise, AttemptSeed(seed, index, 1));
  }
  return frame;
}

uint64_t AttemptPlannerSeed(uint64_t seed, int index) { return AttemptSeed(seed, index, 2); }

ExternalPlanInput FirstAttemptInput(World& world, const RoundOptions& options, uint64_t seed,
                                    Frame* frame_out) {
  Frame frame = RenderAttemptFrame(world, options, seed, 0);
  ExternalPlanInput input;
  input.depth_m = frame.depth_m;
  input.intrinsics = frame.intrinsics;
  input.mask = frame.mask;
  if (frame_out) *frame_out = std::move(frame);
  input.background_m = RenderBackground(world, options);
  input.config_yaml = ToYaml(options.planner);
  input.seed = AttemptPlannerSeed(seed, 0);
  return input;
}

ExternalRoundResult RunExternalRound(World& world, const GripperModel& gripper,
                                     const RoundOptions& options, const std::string& command,
                                     const ExternalOptions& external, uint64_t seed) {
  // Mirrors RunRound (round.cpp) step for step; only the planner call differs.
  options.Validate();
  ValidateExternalCommand(command, "external command");
  external.Validate();
  ExternalRoundResult out;
  RoundResult& result = out.round;
  result.method = options.planner.method;
  result.seed = seed;
  result.objects_at_start = static_cast<int>(world.PresentIds().size());

  TrialOptions trial_options = options.trial;
  if (!trial_options.reach_xy_m) {
    const Eigen::AlignedBox3d interior = world.ContainerInterior();
    trial_options.reach_xy_m =
        Eigen::AlignedBox2d(interior.min().head<2>(), interior.max().head<2>());
  }
  const cv::Mat background_m = RenderBackground(world, options);
  const std::string config_yaml = Uses(command, "config") ? ToYaml(options.planner) : "";

  int failures_in_a_row = 0;
  FailureMemory memory(options.failure_memory, options.avoid_radius_m, options.forget);
  for (int index = 0;; ++index) {
    const std::vector<int> present = world.PresentIds();
    if (present.empty()) {
      result.stop = RoundStop::kEmpty;
      result.message = "the container is empty";
      break;
    }
    if (index >= options.max_attempts) {
      result.stop = RoundStop::kMaxAttempts;
      result.message = "reached " + std::to_string(options.max_attempts) + " attempts";
      break;
    }

    Attempt attempt;
    attempt.index = index;
    attempt.objects_before = static_cast<int>(present.size());

    auto t0 = Clock::now();
    const Frame frame = RenderAttemptFrame(world, options, seed, index);
    attempt.render_ms = MsSince(t0);

    ExternalPlanInput input;
    input.depth_m = frame.depth_m;
    input.intrinsics = frame.intrinsics;
    input.mask = frame.mask;
    input.background_m = background_m;
    input.config_yaml = config_yaml;
    input.seed = AttemptPlannerSeed(seed, index);
    memory.See(frame.depth_m);
    input.avoid = memory.places();
    ExternalPlanResult call = RunExternalPlanner(command, input, external);
    attempt.plan_ms = call.wall_ms;

    if (call.failure == PlannerFailure::kNone) {
      const PlanResult& plan = call.plan;
      if (plan.status != PlanStatus::kOk || plan.grasps.empty()) {
        result.stop = RoundStop::kNoGrasp;
        result.message = "the planner found no grasp: " + plan.message;
        break;
      }
      attempt.grasp = plan.grasps.front();
      try {
        attempt.world_grasp = ToWorldGrasp(attempt.grasp, frame.X_WC);
      } catch (const std::invalid_argument& e) {
        call.failure = PlannerFailure::kBadOutput;
        call.reason = std::string("its best grasp is not a top-down grasp: ") + e.what();
      }
    }
    if (call.failure != PlannerFailure::kNone) {
      attempt.trial.reason = call.reason;
      ++failures_in_a_row;
      result.attempts.push_back(std::move(attempt));
      out.calls.push_back(std::move(call));
      if (failures_in_a_row >= options.max_consecutive_failures) {
        result.stop = RoundStop::kConsecutiveFailures;
        result.message = std::to_string(failures_in_a_row) + " failed attempts in a row";
        break;
      }
      continue;
    }

    const int u = static_cast<int>(std::lround(attempt.grasp.center_px.x));
    const int v = static_cast<int>(std::lround(attempt.grasp.center_px.y));
    if (u >= 0 && v >= 0 && u < frame.ids.cols && v < frame.ids.rows) {
      attempt.target_id = frame.ids.at<uint16_t>(v, u);
    }

    if (options.rebuild_before_trial) world.Rebuild();
    t0 = Clock::now();
    attempt.trial = RunTrial(world.dynamics_world(), gripper, attempt.world_grasp, trial_options);
    attempt.trial_ms = MsSince(t0);
    if (options.on_attempt) options.on_attempt(attempt, frame, call.plan);

    if (attempt.trial.outcome == TrialOutcome::kSuccess) {
      for (int id : attempt.trial.held_ids) {
        world.RemoveObject(id);
        attempt.removed_ids.push_back(id);
      }
      ++result.successes;
      failures_in_a_row = 0;
    } else {
      ++failures_in_a_row;
    }
    memory.Record(attempt.trial.outcome == TrialOutcome::kSuccess, attempt.grasp.p_CG,
                  frame.depth_m, frame.intrinsics);
    t0 = Clock::now();
    const SettleReport settle = world.Settle();
    attempt.settle_ms = MsSince(t0);
    attempt.settle_steps = settle.steps;
    for (int id : settle.removed_ids) attempt.removed_ids.push_back(id);
    result.attempts.push_back(std::move(attempt));
    out.calls.push_back(std::move(call));

    if (failures_in_a_row >= options.max_consecutive_failures) {
      result.stop = RoundStop::kConsecutiveFailures;
      result.message = std::to_string(failures_in_a_row) + " failed attempts in a row";
      break;
    }
  }
  result.objects_left = static_cast<int>(world.PresentIds().size());
  return out;
}

}  // namespace dbp::sim
