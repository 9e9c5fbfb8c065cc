// dbp.sim: scenarios, worlds, rendering, one trial, a clutter-removal round (with the library's
// planner or a Python callable) and sweeps writing what `dbp-sim run` writes. The GIL is released
// while Bullet or the planner runs; a Python planner, progress or attempt callback takes it back
// for its call. Callables are held through shared pointers whose last owner drops them with the
// GIL, since the library copies its options (and their std::function members) on worker threads.
#include <memory>
#include <sstream>

#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/stl.h>

#include "bindings.h"
#include "convert.h"
#include "dbp/sim/experiment.h"
#include "dbp/sim/gripper.h"
#include "dbp/sim/round.h"
#include "dbp/sim/scenario.h"
#include "dbp/sim/trial.h"
#include "dbp/sim/world.h"
#include "options_class.h"
#include "planner.h"

#ifndef DBP_VERSION
#define DBP_VERSION "unknown"
#endif

namespace dbp::python {
namespace {

using namespace dbp::sim;

py::object FromJson(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::boolean:
      return py::bool_(j.get<bool>());
    case nlohmann::json::value_t::number_integer:
      return py::int_(j.get<int64_t>());
    case nlohmann::json::value_t::number_unsigned:
      return py::int_(j.get<uint64_t>());
    case nlohmann::json::value_t::number_float:
      return py::float_(j.get<double>());
    case nlohmann::json::value_t::string:
      return py::str(j.get<std::string>());
    case nlohmann::json::value_t::array: {
      py::list out;
      for (const auto& e : j) out.append(FromJson(e));
      return std::move(out);
    }
    case nlohmann::json::value_t::object: {
      py::dict out;
      for (auto it = j.begin(); it != j.end(); ++it) out[py::str(it.key())] = FromJson(it.value());
      return std::move(out);
    }
    default:
      return py::none();
  }
}

// A Python object shared by copies of a std::function and released with the GIL.
std::shared_ptr<py::object> Hold(py::object o) {
  return std::shared_ptr<py::object>(new py::object(std::move(o)), [](py::object* p) {
    py::gil_scoped_acquire gil;
    delete p;
  });
}

py::object ReadOnly(py::object array) {
  if (!array.is_none()) array.attr("flags").attr("writeable") = false;
  return array;
}

Eigen::Matrix4d Pose(const Eigen::Isometry3d& X) { return X.matrix(); }

Eigen::Isometry3d PoseFromPython(const py::handle& value, const std::string& what) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(value);
  if (!a || a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4) {
    throw py::value_error(what + ": expected a 4x4 homogeneous transform, got " + Repr(value));
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) X.matrix()(r, c) = a.at(r, c);
  }
  return X;
}

// The parameters a Python planner accepts beyond (depth, intrinsics, mask).
struct PlannerSignature {
  bool background = false;
  bool seed = false;
};

PlannerSignature Inspect(const py::object& fn) {
  PlannerSignature s;
  try {
    const py::object params =
        py::module_::import("inspect").attr("signature")(fn).attr("parameters");
    for (const py::handle p : params.attr("values")()) {
      const std::string name = py::str(p.attr("name")).cast<std::string>();
      const bool var_kw = p.attr("kind").equal(
          py::module_::import("inspect").attr("Parameter").attr("VAR_KEYWORD"));
      s.background = s.background || name == "background" || var_kw;
      s.seed = s.seed || name == "seed" || var_kw;
    }
  } catch (const py::error_already_set&) {
    // a builtin without a signature: called with the three positional arguments only
  }
  return s;
}

// The library's planner hook calling a Python planner: (depth, intrinsics, mask[, background=,
// seed=]) -> a Grasp, a list of them, a PlanResult or None. The arrays share the frame's memory
// and are read-only.
std::function<PlanResult(const PlanInput&, const PlannerOptions&)> PlanFunction(
    const py::object& fn, const std::string& name) {
  if (!PyCallable_Check(fn.ptr())) {
    throw py::type_error(name +
                         ": expected a callable (depth, intrinsics, mask) -> grasp or "
                         "None, got " +
                         Repr(fn));
  }
  const PlannerSignature signature = Inspect(fn);
  std::shared_ptr<py::object> held = Hold(fn);
  return [held, signature, name](const PlanInput& in, const PlannerOptions& options) {
    py::gil_scoped_acquire gil;
    py::dict kwargs;
    if (signature.background) kwargs["background"] = ReadOnly(ArrayFromMat(in.background_m));
    if (signature.seed) kwargs["seed"] = options.seed;
    const py::object result = (*held)(ReadOnly(ArrayFromMat(in.depth_m)), in.intrinsics,
                                      ReadOnly(ArrayFromMat(in.workspace.mask)), **kwargs);
    return PlanResultFromPython(result, name);
  };
}

std::string NoiseText(const NoiseOptions& noise) {
  std::string out;
  for (NoiseModel m : noise.models) out += (out.empty() ? "" : "+") + std::string(ToString(m));
  return out.empty() ? "none" : out;
}

Scene SceneFromPython(const py::handle& value, uint64_t seed) {
  if (py::isinstance<Scene>(value)) return value.cast<Scene>();
  if (py::isinstance<Scenario>(value)) return BuildScene(value.cast<const Scenario&>(), seed);
  if (py::isinstance<py::str>(value) ||
      py::isinstance(value, py::module_::import("os").attr("PathLike"))) {
    const std::string s = py::module_::import("os").attr("fspath")(value).cast<std::string>();
    return BuildScene(LoadScenario(s), seed);
  }
  throw py::type_error(
      "scene: expected a dbp.sim.Scene, a Scenario or a scenario name or path, "
      "got " +
      Repr(value));
}

py::dict SettleDict(const SettleReport& r) {
  return py::dict(py::arg("settled") = r.settled, py::arg("steps") = r.steps,
                  py::arg("sim_time_s") = r.sim_time_s, py::arg("wall_time_s") = r.wall_time_s,
                  py::arg("removed_ids") = r.removed_ids,
                  py::arg("max_linear_speed_mps") = r.max_linear_speed_mps,
                  py::arg("max_angular_speed_radps") = r.max_angular_speed_radps);
}

// The gripper argument: None (the scene's), a GripperModel, or a URDF path.
GripperModel GripperFromPython(const py::handle& value, const Scene& scene) {
  if (value.is_none()) return SceneGripper(scene);
  if (py::isinstance<GripperModel>(value)) return value.cast<GripperModel>();
  return LoadGripperUrdf(py::module_::import("os").attr("fspath")(value).cast<std::string>());
}

// What dbp.sim.sweep returns: the records, the summary and the run description.
struct PySweepResult {
  SweepResult result;
  nlohmann::json run;
};

void BindWorld(py::module_& m) {
  m.def("builtin_scenarios", &BuiltinScenarioNames, "The built-in scenario names.");
  py::class_<Scenario>(m, "Scenario", "A parsed scenario file (dbp/sim/scenario.h).")
      .def_readonly("name", &Scenario::name)
      .def_readonly("description", &Scenario::description)
      .def_readonly("source", &Scenario::source)
      .def_readonly("draw", &Scenario::draw)
      .def_readonly("planner_yaml", &Scenario::planner_yaml)
      .def_property_readonly("pool_size",
                             [](const Scenario& s) {
                               int n = 0;
                               for (const ObjectEntry& e : s.objects) n += e.count;
                               return n;
                             })
      .def(
          "build_scene",
          [](const Scenario& s, const py::object& seed) {
            return BuildScene(s, SeedFromPython(seed, "seed"));
          },
          py::arg("seed"), "The seeded scene (object list and drop order).")
      .def("__repr__", [](const Scenario& s) { return "Scenario('" + s.name + "')"; });
  m.def(
      "load_scenario",
      [](const py::object& name_or_path) {
        return LoadScenario(
            py::module_::import("os").attr("fspath")(name_or_path).cast<std::string>());
      },
      py::arg("name_or_path"), "A built-in scenario by name, or a scenario YAML file.");

  py::class_<Scene>(m, "Scene", "The immutable description of a scene (dbp/sim/world.h).")
      .def_readonly("name", &Scene::name)
      .def_property_readonly(
          "object_names",
          [](const Scene& s) {
            std::vector<std::string> names;
            for (const ObjectType& o : s.objects) names.push_back(o.name);
            return names;
          },
          "type of object id 1 + i at index i")
      .def_property_readonly("intrinsics", [](const Scene& s) { return s.camera.intrinsics; })
      .def_property_readonly(
          "X_WC", [](const Scene& s) { return Pose(s.camera.X_WC); },
          "camera pose in the world (4x4)")
      .def_readonly("gripper_urdf", &Scene::gripper_urdf)
      .def("__repr__", [](const Scene& s) {
        return "Scene('" + s.name + "', " + std::to_string(s.objects.size()) + " objects)";
      });

  py::class_<GripperModel>(m, "GripperModel", "A gripper from its URDF (dbp/sim/gripper.h).")
      .def_readonly("source", &GripperModel::source)
      .def_property_readonly("max_opening_m", &GripperModel::MaxOpening)
      .def_property_readonly("min_opening_m", &GripperModel::MinOpening)
      .def_property_readonly("finger_length_below_palm_m", &GripperModel::FingerLengthBelowPalm);
  m.def(
      "load_gripper",
      [](const py::object& path) {
        return LoadGripperUrdf(py::module_::import("os").attr("fspath")(path).cast<std::string>());
      },
      py::arg("path"), "Reads a gripper URDF.");
  m.def("scene_gripper", &SceneGripper, py::arg("scene"),
        "The scene's gripper (its URDF, or the bundled one).");

  py::class_<Frame>(m, "Frame", "One rendered frame (dbp/sim/camera.h).")
      .def_property_readonly(
          "depth_m", [](const Frame& f) { return ArrayFromMat(f.depth_m); },
          "float32 (H, W) z-depth [m], 0 = nothing hit")
      .def_property_readonly(
          "ids", [](const Frame& f) { return ArrayFromMat(f.ids); },
          "uint16 (H, W) object ids, 0 = container, table or nothing")
      .def_property_readonly(
          "mask", [](const Frame& f) { return ArrayFromMat(f.mask); },
          "uint8 (H, W) workspace mask, 255 = inside")
      .def_readonly("intrinsics", &Frame::intrinsics)
      .def_property_readonly("X_WC", [](const Frame& f) { return Pose(f.X_WC); });

  py::class_<WorldSnapshot>(m, "WorldSnapshot", "Poses and velocities of every object.")
      .def_property_readonly("present", [](const WorldSnapshot& s) {
        std::vector<bool> present;
        for (const ObjectState& o : s.objects) present.push_back(o.present);
        return present;
      });

  py::class_<World>(m, "World", "The mutable physics state of a scene (dbp/sim/world.h).")
      .def(py::init([](const py::object& scene, const py::object& seed) {
             return std::make_unique<World>(SceneFromPython(scene, SeedFromPython(seed, "seed")));
           }),
           py::arg("scene"), py::arg("seed") = 0,
           "A world of a Scene, or of a Scenario / scenario name built with `seed`. No object is "
           "present until populate().")
      .def_property_readonly("scene", &World::scene, py::return_value_policy::copy)
      .def(
          "populate",
          [](World& w, const py::object& seed) {
            const uint64_t s = SeedFromPython(seed, "seed");
            PopulateReport r;
            {
              py::gil_scoped_release release;
              r = w.Populate(s);
            }
            return py::dict(py::arg("dropped") = r.dropped, py::arg("drop_steps") = r.drop_steps,
                            py::arg("settle") = SettleDict(r.settle),
                            py::arg("wall_time_s") = r.wall_time_s);
          },
          py::arg("seed"), "Drops every absent object with seeded poses, then settles.")
      .def(
          "settle",
          [](World& w) {
            SettleReport r;
            {
              py::gil_scoped_release release;
              r = w.Settle();
            }
            return SettleDict(r);
          },
          "Steps until settled (or timed out), removing objects that left the container.")
      .def("step", &World::Step, py::arg("steps") = 1, py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("object_count", &World::object_count)
      .def("present_ids", &World::PresentIds)
      .def("is_present", &World::IsPresent, py::arg("id"))
      .def("remove_object", &World::RemoveObject, py::arg("id"))
      .def(
          "object_pose", [](const World& w, int id) { return Pose(w.ObjectPose(id)); },
          py::arg("id"), "Pose of object `id` in the world (4x4).")
      .def(
          "place_object",
          [](World& w, int id, const py::object& X_WO) {
            w.PlaceObject(id, PoseFromPython(X_WO, "X_WO"));
          },
          py::arg("id"), py::arg("X_WO"))
      .def("snapshot", &World::Snapshot)
      .def("restore", &World::Restore, py::arg("snapshot"),
           py::call_guard<py::gil_scoped_release>())
      .def("rebuild", &World::Rebuild, py::call_guard<py::gil_scoped_release>())
      .def_property_readonly(
          "container_interior",
          [](const World& w) {
            const Eigen::AlignedBox3d b = w.ContainerInterior();
            return py::make_tuple(Eigen::Vector3d(b.min()), Eigen::Vector3d(b.max()));
          },
          "(min, max) corners of the container's interior [m]")
      .def("render", &World::Render, py::call_guard<py::gil_scoped_release>(),
           "Depth, ids and workspace mask of the scene camera.");
}

void BindTrials(py::module_& m) {
  OptionsClass<WorldGrasp>(m, "WorldGrasp", "world_grasp", "A top-down grasp in the world frame.")
      .Property(
          "p_WG", [](const WorldGrasp& g) { return Eigen::Vector3d(g.p_WG); },
          [](WorldGrasp& g, const py::object& v) { g.p_WG = Vector3FromPython(v, "p_WG"); },
          "TCP at the end of the descent [m]")
      .Field("yaw_rad", &WorldGrasp::yaw_rad, "closing axis from +x_W towards +y_W [rad]")
      .Field("width_m", &WorldGrasp::width_m, "opening before the descent [m], > 0")
      .Finish(
          +[](const WorldGrasp&) {}, /*comparable=*/false);
  m.def(
      "to_world_grasp",
      [](const Grasp& grasp, const py::object& X_WC) {
        return ToWorldGrasp(grasp, PoseFromPython(X_WC, "X_WC"));
      },
      py::arg("grasp"), py::arg("X_WC"), "A planner grasp (camera frame) in the world.");

  OptionsClass<TrialOptions>(m, "TrialOptions", "trial", "Grasp trial parameters (trial.h).")
      .Field("time_step_s", &TrialOptions::time_step_s, "[s]")
      .Field("descent_step_m", &TrialOptions::descent_step_m, "[m]")
      .Field("start_clearance_m", &TrialOptions::start_clearance_m, "[m]")
      .Field("start_height_m", &TrialOptions::start_height_m, "[m] or None")
      .Property(
          "on_descent_contact",
          [](const TrialOptions& o) { return std::string(ToString(o.on_descent_contact)); },
          [](TrialOptions& o, const std::string& s) {
            o.on_descent_contact = ParseDescentContactPolicy(s, "trial.on_descent_contact");
          },
          "'push', 'stop' or 'abort'")
      .Field("descent_speed_mps", &TrialOptions::descent_speed_mps, "[m/s]")
      .Field("push_force_limit_n", &TrialOptions::push_force_limit_n, "[N]")
      .Field("floor_contact_height_m", &TrialOptions::floor_contact_height_m, "[m]")
      .Field("closing_speed_mps", &TrialOptions::closing_speed_mps, "[m/s]")
      .Field("grip_force_n", &TrialOptions::grip_force_n, "[N], 0 = the URDF effort")
      .Field("stall_speed_mps", &TrialOptions::stall_speed_mps, "[m/s]")
      .Field("stall_steps", &TrialOptions::stall_steps, "[steps]")
      .Field("max_close_time_s", &TrialOptions::max_close_time_s, "[s]")
      .Field("squeeze_time_s", &TrialOptions::squeeze_time_s, "[s]")
      .Field("lift_height_m", &TrialOptions::lift_height_m, "[m]")
      .Field("lift_time_s", &TrialOptions::lift_time_s, "[s]")
      .Field("hold_time_s", &TrialOptions::hold_time_s, "[s]")
      .Field("success_lift_m", &TrialOptions::success_lift_m, "[m]")
      .Field("min_finger_gap_m", &TrialOptions::min_finger_gap_m, "[m]")
      .Field("dynamic_margin_m", &TrialOptions::dynamic_margin_m, "[m]")
      .Field("freeze_distant_objects", &TrialOptions::freeze_distant_objects, "")
      .Field("freeze_when_clear", &TrialOptions::freeze_when_clear, "")
      .Field("clear_margin_m", &TrialOptions::clear_margin_m, "[m]")
      .Finish(&CallValidate<TrialOptions>);

  py::class_<TrialResult>(m, "TrialResult", "Everything a trial did (trial.h).")
      .def_property_readonly(
          "outcome", [](const TrialResult& t) { return std::string(ToString(t.outcome)); },
          "'success', 'collision_on_descent', 'empty_grasp', 'slipped', "
          "'out_of_reach' or 'initial_collision'")
      .def_property_readonly(
          "success", [](const TrialResult& t) { return t.outcome == TrialOutcome::kSuccess; })
      .def_readonly("reason", &TrialResult::reason)
      .def_readonly("held_ids", &TrialResult::held_ids)
      .def_readonly("descent_blocked", &TrialResult::descent_blocked)
      .def_readonly("start_z_m", &TrialResult::start_z_m)
      .def_readonly("target_z_m", &TrialResult::target_z_m)
      .def_readonly("stop_z_m", &TrialResult::stop_z_m)
      .def_readonly("steps", &TrialResult::steps)
      .def_readonly("wall_time_ms", &TrialResult::wall_time_ms)
      .def("to_dict", [](const TrialResult& t) { return FromJson(ToJson(t)); })
      .def("__repr__", [](const TrialResult& t) {
        return "TrialResult('" + std::string(ToString(t.outcome)) + "', '" + t.reason + "')";
      });

  m.def(
      "run_trial",
      [](World& world, const py::object& grasp, const py::object& options,
         const py::object& gripper, bool rebuild) {
        WorldGrasp g;
        if (py::isinstance<WorldGrasp>(grasp)) {
          g = grasp.cast<WorldGrasp>();
        } else if (py::isinstance<Grasp>(grasp)) {
          g = ToWorldGrasp(grasp.cast<const Grasp&>(), world.scene().camera.X_WC);
        } else {
          throw py::type_error(
              "grasp: expected a dbp.Grasp (camera frame) or a "
              "dbp.sim.WorldGrasp, got " +
              Repr(grasp));
        }
        TrialOptions o = options.is_none() ? TrialOptions() : options.cast<TrialOptions>();
        if (!o.reach_xy_m) {
          const Eigen::AlignedBox3d b = world.ContainerInterior();
          o.reach_xy_m = Eigen::AlignedBox2d(b.min().head<2>(), b.max().head<2>());
        }
        o.Validate();
        const GripperModel model = GripperFromPython(gripper, world.scene());
        py::gil_scoped_release release;
        if (rebuild) world.Rebuild();
        return RunTrial(world.dynamics_world(), model, g, o);
      },
      py::arg("world"), py::arg("grasp"), py::kw_only(), py::arg("options") = py::none(),
      py::arg("gripper") = py::none(), py::arg("rebuild") = true,
      "One grasp trial in `world` (the grasp in the camera frame of the scene, or in the world): "
      "descend, close, lift, hold, judge. Reach is limited to the container's interior.");
}

void BindRounds(py::module_& m) {
  OptionsClass<RoundOptions>(m, "RoundOptions", "round", "A clutter-removal round (round.h).")
      .Field("planner", &RoundOptions::planner, "dbp.PlannerOptions")
      .Field("trial", &RoundOptions::trial, "TrialOptions")
      .Property(
          "noise", [](const RoundOptions& o) { return NoiseText(o.noise); },
          [](RoundOptions& o, const std::string& s) {
            o.noise.models = ParseNoiseModels(s, "round.noise");
          },
          "depth noise: 'none' or stages joined by '+' (gaussian, gamma, dropout, quantise)")
      .Field("max_attempts", &RoundOptions::max_attempts, "[1, 100000]")
      .Field("max_consecutive_failures", &RoundOptions::max_consecutive_failures, "[1, 100000]")
      .Field("failure_memory", &RoundOptions::failure_memory,
             "keep the next plans away from failed grasp points until they are forgotten")
      .Field("avoid_radius_m", &RoundOptions::avoid_radius_m, "radius of a failed place [m]")
      .Property(
          "forget", [](const RoundOptions& o) { return std::string(ToString(o.forget.rule)); },
          [](RoundOptions& o, const std::string& s) {
            o.forget.rule = ParseForgetRule(s, "round.forget");
          },
          "when a failed place is forgotten: 'on-change' (at a success, if the depth within "
          "5 cm of it changed since its failure) or 'on-success'")
      .Field("use_background", &RoundOptions::use_background, "give the planner the empty bin")
      .Field("rebuild_before_trial", &RoundOptions::rebuild_before_trial, "fresh solver per trial")
      .Finish(&CallValidate<RoundOptions>, /*comparable=*/false);

  py::class_<Attempt>(m, "Attempt", "One attempt of a round (round.h).")
      .def_readonly("index", &Attempt::index)
      .def_readonly("grasp", &Attempt::grasp)
      .def_readonly("world_grasp", &Attempt::world_grasp)
      .def_readonly("target_id", &Attempt::target_id)
      .def_readonly("trial", &Attempt::trial)
      .def_readonly("removed_ids", &Attempt::removed_ids)
      .def_readonly("objects_before", &Attempt::objects_before)
      .def_readonly("render_ms", &Attempt::render_ms)
      .def_readonly("plan_ms", &Attempt::plan_ms)
      .def_readonly("trial_ms", &Attempt::trial_ms)
      .def_readonly("settle_ms", &Attempt::settle_ms)
      .def_readonly("settle_steps", &Attempt::settle_steps);

  py::class_<RoundResult>(m, "RoundResult", "A whole round (round.h).")
      .def_property_readonly(
          "stop", [](const RoundResult& r) { return std::string(ToString(r.stop)); },
          "'empty', 'no_grasp', 'consecutive_failures' or 'max_attempts'")
      .def_readonly("message", &RoundResult::message)
      .def_property_readonly("method",
                             [](const RoundResult& r) { return std::string(ToString(r.method)); })
      .def_readonly("seed", &RoundResult::seed)
      .def_readonly("attempts", &RoundResult::attempts)
      .def_readonly("objects_at_start", &RoundResult::objects_at_start)
      .def_readonly("objects_left", &RoundResult::objects_left)
      .def_readonly("successes", &RoundResult::successes)
      .def_property_readonly("success_rate", &RoundResult::SuccessRate)
      .def(
          "to_dict", [](const RoundResult& r) { return FromJson(ToJson(r)); },
          "What `dbp-sim trial --json` writes for the round, as Python objects.")
      .def("to_json", [](const RoundResult& r) { return ToJson(r).dump(2) + "\n"; })
      .def("summary", &Summary, "One line per attempt and a closing line.");

  m.def(
      "run_round",
      [](World& world, const py::object& options, const py::object& seed, const py::object& planner,
         const py::object& gripper, const py::object& on_attempt) {
        RoundOptions o = options.is_none() ? RoundOptions() : options.cast<RoundOptions>();
        if (!planner.is_none()) o.plan_function = PlanFunction(planner, "planner");
        if (!on_attempt.is_none()) {
          std::shared_ptr<py::object> held = Hold(on_attempt);
          o.on_attempt = [held](const Attempt& a, const Frame& frame, const PlanResult& result) {
            py::gil_scoped_acquire gil;
            PyPlanResult r;
            r.result = result;
            r.method = Method::kDbp;
            r.total_grasps = result.grasps.size();
            (*held)(a, frame, r);
          };
        }
        o.Validate();
        const uint64_t s = SeedFromPython(seed, "seed");
        const GripperModel model = GripperFromPython(gripper, world.scene());
        py::gil_scoped_release release;
        return RunRound(world, model, o, s);
      },
      py::arg("world"), py::arg("options") = py::none(), py::arg("seed") = 0, py::kw_only(),
      py::arg("planner") = py::none(), py::arg("gripper") = py::none(),
      py::arg("on_attempt") = py::none(),
      "A clutter-removal round on a populated world: render, plan, trial, remove, settle until "
      "the container is empty, the planner finds nothing or too many attempts fail. `planner` is "
      "a Python callable (depth, intrinsics, mask[, background=, seed=]) -> dbp.Grasp, a list "
      "of them, a dbp.PlanResult or None; by default the library's planner with "
      "options.planner. The GIL is released except while the Python planner runs.");
}

void BindSweeps(py::module_& m) {
  OptionsClass<SweepOptions>(m, "SweepOptions", "sweep",
                             "A sweep, as `dbp-sim run` takes it "
                             "(experiment.h).")
      .Field("scenario", &SweepOptions::scenario, "built-in name or scenario YAML")
      .Field("methods", &SweepOptions::methods, "library methods, 'oracle' or 'external:COMMAND'")
      .Field("gmm_modes", &SweepOptions::gmm_modes, "'points2d', 'weighted1d' (empty = config)")
      .Property(
          "seeds",
          [](const SweepOptions& o) {
            return std::to_string(o.seeds.first) + "-" + std::to_string(o.seeds.last);
          },
          [](SweepOptions& o, const std::string& s) { o.seeds = ParseSeedRange(s, "seeds"); },
          "'A-B' (both included) or 'A'")
      .Property(
          "shard",
          [](const SweepOptions& o) {
            return std::to_string(o.shard.index) + "/" + std::to_string(o.shard.count);
          },
          [](SweepOptions& o, const std::string& s) { o.shard = ParseShard(s, "shard"); },
          "'i/N': part i (0-based) of N")
      .Field("jobs", &SweepOptions::jobs, "worker threads, [1, 256]")
      .Field("noise", &SweepOptions::noise, "'none' or stages joined by '+'")
      .Field("config_path", &SweepOptions::config_path, "planner YAML ('' = the scenario's)")
      .Field("max_attempts", &SweepOptions::max_attempts, "per round")
      .Field("max_consecutive_failures", &SweepOptions::max_consecutive_failures, "per round")
      .Field("failure_memory", &SweepOptions::failure_memory, "RoundOptions.failure_memory")
      .Field("avoid_radius_m", &SweepOptions::avoid_radius_m, "RoundOptions.avoid_radius_m [m]")
      .Field("forget", &SweepOptions::forget, "RoundOptions.forget: 'on-change' or 'on-success'")
      .Property(
          "external_timeout_s", [](const SweepOptions& o) { return o.external.timeout_s; },
          [](SweepOptions& o, double t) { o.external.timeout_s = t; },
          "time-out of one external planner call [s]")
      .Field("descent", &SweepOptions::descent, "'push', 'stop' or 'abort'")
      .Field("push_force_limit_n", &SweepOptions::push_force_limit_n, "[N]")
      .Field("freeze_when_clear", &SweepOptions::freeze_when_clear,
             "TrialOptions.freeze_when_clear")
      .Field("frames_dir", &SweepOptions::frames_dir, "save every attempt's frame here ('' = no)")
      .Finish(&CallValidate<SweepOptions>);

  py::class_<PySweepResult>(m, "SweepResult", "The records of a sweep (experiment.h).")
      .def_property_readonly(
          "attempts",
          [](const PySweepResult& r) {
            py::list out;
            for (const AttemptRecord& a : r.result.attempts) out.append(FromJson(ToJson(a)));
            return out;
          },
          "one dict per attempt, as the lines of attempts.jsonl")
      .def_property_readonly(
          "rounds",
          [](const PySweepResult& r) {
            py::list out;
            for (const RoundRecord& a : r.result.rounds) out.append(FromJson(ToJson(a)));
            return out;
          },
          "one dict per round, as the lines of rounds.jsonl")
      .def_property_readonly("wall_time_s",
                             [](const PySweepResult& r) { return r.result.wall_time_s; })
      .def_property_readonly(
          "run_info", [](const PySweepResult& r) { return FromJson(r.run); }, "what run.json holds")
      .def(
          "summary",
          [](const PySweepResult& r) {
            return FromJson(SummaryToJson(Summarize(r.result.attempts, r.result.rounds)));
          },
          "summary.json as Python objects")
      .def("summary_markdown", [](const PySweepResult& r) {
        return SummaryToMarkdown(Summarize(r.result.attempts, r.result.rounds));
      });

  m.def(
      "sweep",
      [](const py::object& options, const py::object& planners, const py::object& out,
         const std::string& command, const py::object& progress, const py::kwargs& kwargs) {
        SweepOptions o;
        if (!options.is_none()) o = options.cast<SweepOptions>();
        if (kwargs.size() > 0) {
          py::object self = py::cast(o);
          SetFields(self, kwargs, "");
          o = self.cast<SweepOptions>();
        }
        // Python planners: name -> callable, recorded under their names.
        std::vector<std::pair<std::string, py::object>> python;
        if (!planners.is_none()) {
          for (const auto& item : planners.cast<py::dict>()) {
            python.emplace_back(py::str(item.first).cast<std::string>(),
                                py::reinterpret_borrow<py::object>(item.second));
          }
        }
        const std::vector<std::string> library_methods = o.methods;
        // A sweep of Python planners alone is prepared with one library method and its cells
        // then dropped; the Python cells copy its round options.
        SweepOptions prepared = o;
        if (library_methods.empty() && !python.empty()) prepared.methods = {"random"};
        SweepPlan plan = PrepareSweep(prepared);
        SweepPlan::Cell base = plan.cells.front();
        if (library_methods.empty()) plan.cells.clear();
        for (const auto& [name, fn] : python) {
          if (std::find(library_methods.begin(), library_methods.end(), name) !=
              library_methods.end()) {
            throw py::value_error("planners: '" + name + "' is also in methods");
          }
          for (const SweepPlan::Cell& c : plan.cells) {
            if (c.method.name == name) {
              throw py::value_error("planners: '" + name + "' is also the name of " +
                                    c.method.text);
            }
          }
          SweepPlan::Cell cell = base;
          cell.method = MethodSpec();
          cell.method.name = name;
          cell.variant = "-";
          cell.round.plan_function = PlanFunction(fn, "planners['" + name + "']");
          plan.cells.push_back(std::move(cell));
        }
        std::sort(plan.cells.begin(), plan.cells.end(),
                  [](const SweepPlan::Cell& a, const SweepPlan::Cell& b) {
                    return std::tie(a.method.name, a.variant) < std::tie(b.method.name, b.variant);
                  });
        plan.options.methods = library_methods;
        for (const auto& p : python) plan.options.methods.push_back(p.first);

        ProgressCallback callback;
        if (!progress.is_none()) {
          std::shared_ptr<py::object> held = Hold(progress);
          callback = [held](const SweepProgress& p) {
            py::gil_scoped_acquire gil;
            (*held)(py::dict(
                py::arg("rounds_done") = p.rounds_done, py::arg("rounds_total") = p.rounds_total,
                py::arg("attempts_done") = p.attempts_done, py::arg("elapsed_s") = p.elapsed_s));
          };
        }
        const std::string dir =
            out.is_none() ? "" : py::module_::import("os").attr("fspath")(out).cast<std::string>();
        PySweepResult r;
        {
          py::gil_scoped_release release;
          r.result = RunSweep(plan, callback);
          r.run = RunInfo(plan, r.result, command, DBP_VERSION);
          if (!dir.empty()) WriteSweepOutputs(dir, r.result.attempts, r.result.rounds, r.run);
        }
        return r;
      },
      py::arg("options") = py::none(), py::kw_only(), py::arg("planners") = py::none(),
      py::arg("out") = py::none(), py::arg("command") = "dbp.sim.sweep",
      py::arg("progress") = py::none(),
      "A sweep of seeds x planners, as `dbp-sim run` runs it: `options` (SweepOptions) or its "
      "fields as keywords; `planners` maps names to Python planners (as run_round takes them), "
      "recorded under those names; with `out` the same files as `dbp-sim run --out` are "
      "written (attempts.jsonl, rounds.jsonl, summary.json, summary.md, the plots, run.json).");
}

}  // namespace

void BindSim(py::module_& m) {
  BindWorld(m);
  BindTrials(m);
  BindRounds(m);
  BindSweeps(m);
}

}  // namespace dbp::python
