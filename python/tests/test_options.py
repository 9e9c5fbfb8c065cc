"""Options objects: keyword construction, ValueError naming the field and the value."""
import copy

import pytest

import dbp


def test_defaults_are_the_librarys(cli):
    import subprocess
    printed = subprocess.run([cli, "config", "--print-defaults"], capture_output=True, text=True,
                             check=True).stdout
    assert dbp.PlannerOptions().to_yaml() == printed
    assert dbp.PlannerOptions() == dbp.PlannerOptions.from_yaml(printed)


def test_keyword_construction_and_nesting():
    o = dbp.PlannerOptions(method="pca", seed=3, dbscan={"eps_px": 6},
                           evaluator=dbp.EvaluatorOptions(c_px=40, gmm={"max_iterations": 7}))
    assert o.method == "pca" and o.seed == 3
    assert o.dbscan.eps_px == 6 and o.dbscan.min_samples == 5
    assert o.evaluator.c_px == 40 and o.evaluator.gmm.max_iterations == 7
    o.dbscan.min_samples = 9  # nested objects are references into their parent
    assert o.dbscan.min_samples == 9
    assert o.to_dict()["dbscan"] == {"eps_px": 6.0, "min_samples": 9}
    again = dbp.PlannerOptions.from_yaml(o.to_yaml())
    assert again == o and again != dbp.PlannerOptions()
    assert copy.deepcopy(o) == o
    assert "eps_px=6.0" in repr(o.dbscan)


@pytest.mark.parametrize("cls,kwargs,error,pattern", [
    (dbp.DbscanOptions, {"eps_px": -1}, ValueError, r"dbscan.eps_px must be in \(0, 100\], got -1"),
    (dbp.DbscanOptions, {"eps_px": float("nan")}, ValueError, r"dbscan.eps_px .* got nan"),
    (dbp.DbscanOptions, {"min_samples": 0}, ValueError, r"dbscan.min_samples must be >= 1, got 0"),
    (dbp.DbscanOptions, {"eps_px": "a"}, TypeError, r"dbscan.eps_px: cannot be 'a'"),
    (dbp.DbscanOptions, {"min_samples": 2.5}, TypeError, r"dbscan.min_samples: cannot be 2.5"),
    (dbp.DbscanOptions, {"eps": 3}, TypeError, r"dbscan.eps: unknown option"),
    (dbp.DepthFilterOptions, {"keep_fraction": 2}, ValueError, r"filter.keep_fraction .* got 2"),
    (dbp.DdiOptions, {"window": 4}, ValueError, r"ddi.window .*4"),
    (dbp.CandidateOptions, {"num_angles": 0}, ValueError, r"candidates.num_angles .*0"),
    (dbp.EvaluatorOptions, {"gmm_mode": "nope"}, ValueError, r"evaluator.gmm_mode.*nope"),
    (dbp.ReachOptions, {"k": 11}, ValueError, r"reach.k .*11"),
    (dbp.ModifierOptions, {"margin_m": -0.1}, ValueError, r"modifier.margin_m .*-0.1"),
    (dbp.PlannerOptions, {"dbscan": {"eps_px": 500}}, ValueError, r"dbscan.eps_px .* got 500"),
    (dbp.PlannerOptions, {"dbscan": {"foo": 1}}, TypeError, r"dbscan.foo: unknown option"),
    (dbp.PlannerOptions, {"method": "nonsense"}, ValueError, r"method.*nonsense"),
    (dbp.PlannerOptions, {"grasps_per_cluster": 0}, ValueError, r"grasps_per_cluster .*0"),
    (dbp.PlannerOptions, {"seed": -1}, TypeError, r"seed: cannot be -1"),
])
def test_bad_values_name_the_field(cls, kwargs, error, pattern):
    with pytest.raises(error, match=pattern):
        cls(**kwargs)


def test_validate_catches_later_assignments():
    o = dbp.PlannerOptions()
    o.evaluator.gmm.max_iterations = 0
    with pytest.raises(ValueError, match=r"gmm.max_iterations"):
        o.validate()
    with pytest.raises(ValueError, match=r"gmm.max_iterations"):
        dbp.plan([[0.5]], [[1, 0, 0], [0, 1, 0], [0, 0, 1]], config=o)


def test_intrinsics_object():
    k = dbp.Intrinsics(fx=600, fy=601, cx=320, cy=240, width=640, height=480)
    assert k.K.tolist() == [[600, 0, 320], [0, 601, 240], [0, 0, 1]]
    assert dbp.Intrinsics.from_value(k.K) == dbp.Intrinsics(fx=600, fy=601, cx=320, cy=240)
    assert k.to_dict()["width"] == 640
    with pytest.raises(ValueError, match=r"intrinsics.fy"):
        dbp.Intrinsics(fx=600, fy=0, cx=320, cy=240)
    with pytest.raises(ValueError, match=r"intrinsics.*width"):
        dbp.Intrinsics(fx=600, fy=600, cx=320, cy=240, width=640)
