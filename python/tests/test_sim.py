"""dbp.sim: scenarios, worlds, rendering, trials, rounds with a Python planner, sweeps writing what
`dbp-sim run` writes. Small: table-20, one seed, a few attempts."""
import json
import pathlib
import sys

import numpy as np
import pytest

import dbp
from conftest import run_cli
from planners import nearest_point_planner

if not dbp.has_sim:
    pytest.skip("built without DBP_BUILD_SIM", allow_module_level=True)
import dbp.sim  # noqa: E402

TIMING_KEYS = {"render_ms", "plan_ms", "trial_ms", "settle_ms", "populate_ms"}


@pytest.fixture(scope="module")
def table_world():
    world = dbp.sim.World(dbp.sim.load_scenario("table-20"), seed=1)
    world.populate(1)
    return world


def test_scenarios():
    assert {"table-20", "bin-45", "cosmetics"} <= set(dbp.sim.builtin_scenarios())
    s = dbp.sim.load_scenario("table-20")
    assert s.name == "table-20" and s.pool_size >= 20
    scene = s.build_scene(3)
    assert len(scene.object_names) == 20 and scene.object_names == s.build_scene(3).object_names
    with pytest.raises(ValueError, match=r"table-20"):  # the message lists the built-in names
        dbp.sim.load_scenario("no-such-scenario")
    with pytest.raises(TypeError, match=r"seed"):
        s.build_scene(0.5)


def test_populate_and_render(table_world):
    ids = table_world.present_ids()
    assert 15 <= len(ids) <= 20 and table_world.object_count == 20
    frame = table_world.render()
    assert frame.depth_m.shape == (480, 640) and frame.depth_m.dtype == np.float32
    assert frame.ids.dtype == np.uint16 and frame.mask.dtype == np.uint8
    seen = set(np.unique(frame.ids)) - {0}
    assert seen <= set(ids) and len(seen) >= len(ids) - 3
    # Objects lie on the table, so they are closer to the camera looking down than the table.
    objects = frame.depth_m[frame.ids > 0]
    table = frame.depth_m[(frame.ids == 0) & (frame.mask > 0)]
    assert objects.mean() < table.mean() - 0.01
    pose = table_world.object_pose(ids[0])
    assert pose.shape == (4, 4) and np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3))


def test_trial_of_a_planned_grasp_is_deterministic():
    outcomes = []
    for _ in range(2):
        world = dbp.sim.World("table-20", seed=2)
        world.populate(2)
        frame = world.render()
        r = dbp.plan(frame.depth_m, frame.intrinsics, mask=frame.mask)
        trial = dbp.sim.run_trial(world, r.grasps[0])
        outcomes.append((trial.outcome, trial.stop_z_m, trial.held_ids, trial.steps))
    assert outcomes[0] == outcomes[1]
    assert outcomes[0][0] in {"success", "collision_on_descent", "empty_grasp", "slipped",
                              "out_of_reach", "initial_collision"}
    assert (outcomes[0][0] == "success") == bool(outcomes[0][2])


def test_round_with_a_python_planner():
    world = dbp.sim.World("table-20", seed=1)
    world.populate(1)
    calls = []

    def planner(depth, intrinsics, mask, seed):
        assert not depth.flags.writeable  # the frame is shared, read-only
        calls.append(seed)
        return nearest_point_planner(depth, intrinsics, mask)

    options = dbp.sim.RoundOptions(max_attempts=3)
    r = dbp.sim.run_round(world, options, seed=1, planner=planner)
    assert 1 <= len(r.attempts) <= 3 and len(calls) >= len(r.attempts)
    assert len(set(calls)) == len(calls)  # a planner seed per attempt
    assert r.successes == sum(a.trial.success for a in r.attempts)
    for a in r.attempts:
        assert a.grasp.width_m == pytest.approx(0.07) and a.grasp.angle_deg == 90.0
    assert json.loads(r.to_json())["attempt_count"] == len(r.attempts)


def test_python_planner_errors_reach_the_caller():
    world = dbp.sim.World("table-20", seed=1)
    world.populate(1)

    def failing(depth, intrinsics, mask):
        raise RuntimeError("the network is not loaded")

    with pytest.raises(RuntimeError, match=r"the network is not loaded"):
        dbp.sim.run_round(world, seed=1, planner=failing)
    with pytest.raises(TypeError, match=r"planner returned 3"):
        dbp.sim.run_round(world, seed=1, planner=lambda d, k, m: 3)
    with pytest.raises(TypeError, match=r"planner: expected a callable"):
        dbp.sim.run_round(world, seed=1, planner=5)
    r = dbp.sim.run_round(world, seed=1, planner=lambda d, k, m: None)
    assert r.stop == "no_grasp" and r.attempts == [] and "returned None" in r.message


def drop_timings(records, also=()):
    """The records without their wall times, the planner's name and the keys in `also`."""
    return [{k: v for k, v in r.items() if k not in TIMING_KEYS and k != "method" and k not in also}
            for r in records]


def test_python_planner_equals_the_same_planner_run_as_external(tmp_path):
    script = f"{sys.executable} {pathlib.Path(__file__).with_name('external_planner.py')}"
    external = f"external:{script} {{depth_npy}} {{intrinsics}} {{mask}} {{out}}"
    common = dict(scenario="table-20", seeds="1", max_attempts=3)
    ext = dbp.sim.sweep(methods=[external], **common)
    py = dbp.sim.sweep(methods=[], planners={"nearest": nearest_point_planner}, **common)
    assert len(ext.attempts) >= 1
    assert all(a["outcome"] not in ("planner_error", "planner_bad_output", "planner_timeout")
               for a in ext.attempts), ext.attempts[0]["reason"]
    # Neither the external planner (no {config}) nor the Python planner has a mixture: "-".
    assert {a["variant"] for a in py.attempts} == {"-"} == {a["variant"] for a in ext.attempts}
    assert drop_timings(py.attempts, ["variant"]) == drop_timings(ext.attempts, ["variant"])
    assert drop_timings(py.rounds, ["variant"]) == drop_timings(ext.rounds, ["variant"])
    assert {r["method"] for r in py.rounds} == {"nearest"}


def test_sweep_writes_what_dbp_sim_run_writes(sim_cli, tmp_path):
    cli_out, py_out = tmp_path / "cli", tmp_path / "py"
    run_cli([sim_cli, "run", "--scenario", "table-20", "--method", "pca", "--method", "random",
             "--seeds", "1-2", "--max-attempts", "2", "--jobs", "2", "--progress", "none",
             "--out", cli_out], expect=0)
    progress = []
    r = dbp.sim.sweep(scenario="table-20", methods=["pca", "random"], seeds="1-2",
                      max_attempts=2, jobs=2, out=py_out, progress=progress.append)
    files = sorted(p.name for p in cli_out.iterdir())
    assert sorted(p.name for p in py_out.iterdir()) == files
    assert {"attempts.jsonl", "rounds.jsonl", "summary.json", "summary.md", "run.json",
            "gsr-table-20.png"} <= set(files)
    for name in ("attempts.jsonl", "rounds.jsonl"):
        lines = [[json.loads(x) for x in (d / name).read_text().splitlines()]
                 for d in (cli_out, py_out)]
        assert drop_timings(lines[0]) == drop_timings(lines[1]) and lines[1]
    assert drop_timings(r.attempts) == drop_timings(
        [json.loads(x) for x in (py_out / "attempts.jsonl").read_text().splitlines()])
    summaries = [json.loads((d / "summary.json").read_text()) for d in (cli_out, py_out)]
    assert summaries[0]["cells"] == summaries[1]["cells"] == r.summary()["cells"]
    assert len(progress) == 4 and progress[-1]["rounds_done"] == 4
    assert r.run_info["methods"] == ["pca", "random"]


def test_sweep_option_errors():
    with pytest.raises(ValueError, match=r"seeds"):
        dbp.sim.sweep(scenario="table-20", seeds="5-1")
    with pytest.raises(ValueError, match=r"--jobs|jobs"):
        dbp.sim.sweep(scenario="table-20", jobs=0)
    with pytest.raises(TypeError, match=r"jbos: unknown option"):
        dbp.sim.sweep(scenario="table-20", jbos=2)
    with pytest.raises(ValueError, match=r"planners: 'pca' is also in methods"):
        dbp.sim.sweep(methods=["pca"], planners={"pca": nearest_point_planner})
    with pytest.raises(ValueError, match=r"planners: 'mine' is also the name of external:mine="):
        dbp.sim.sweep(methods=["external:mine=p {depth} {out}"],
                      planners={"mine": nearest_point_planner})
    with pytest.raises(ValueError, match=r"round.max_attempts|max_attempts"):
        dbp.sim.RoundOptions(max_attempts=0)
    with pytest.raises(ValueError, match=r"round.avoid_radius_m"):
        dbp.sim.RoundOptions(failure_memory=True, avoid_radius_m=0.0)
    with pytest.raises(ValueError, match=r"round.forget.*'never'"):
        dbp.sim.RoundOptions(forget="never")
    assert dbp.sim.RoundOptions().forget == "on-change"
    assert dbp.sim.RoundOptions(forget="on-success").forget == "on-success"
    with pytest.raises(ValueError, match=r"trial.on_descent_contact.*nope"):
        dbp.sim.TrialOptions(on_descent_contact="nope")
