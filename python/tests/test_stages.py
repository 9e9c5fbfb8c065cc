"""Each stage on its own: the chain of stages gives what dbp.plan gives, results share memory
with their owners, and the stages check their arguments."""
import math

import numpy as np
import pytest

import dbp
from conftest import ARC_ROI


def ddi_reference(depth, window=3):
    """The DDI of ddi.h written out: max(0, max over valid neighbours of d' - d), 0 where the
    centre has no reading."""
    h, w = depth.shape
    r = window // 2
    valid = (depth > 0) & np.isfinite(depth)
    out = np.zeros_like(depth)
    for v in range(h):
        for u in range(w):
            if not valid[v, u]:
                continue
            best = 0.0
            for dv in range(-r, r + 1):
                for du in range(-r, r + 1):
                    vv, uu = v + dv, u + du
                    if (dv or du) and 0 <= vv < h and 0 <= uu < w and valid[vv, uu]:
                        best = max(best, float(depth[vv, uu]) - float(depth[v, u]))
            out[v, u] = best
    return out


def test_ddi_matches_its_definition():
    rng = np.random.default_rng(5)
    depth = rng.uniform(0.5, 0.7, (12, 17)).astype(np.float32)
    depth[3, 4] = 0
    depth[7, 9] = np.nan
    depth[0, :] = 0.45
    for window in (3, 5):
        got = dbp.ddi(depth, dbp.DdiOptions(window=window))
        assert got.dtype == np.float32 and got.shape == depth.shape
        assert np.allclose(got, ddi_reference(depth, window), atol=1e-7)


def test_stage_chain_reproduces_the_plan(arc):
    options = dbp.PlannerOptions()
    result = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI, background=arc["background"])
    kept = dbp.filter_depth(arc["depth"], roi=ARC_ROI, background=arc["background"],
                            options=options.filter)
    assert np.array_equal(kept.pixels, result.kept.pixels)
    assert np.array_equal(kept.depth_m, result.kept.depth_m)
    assert kept.threshold_m == result.kept.threshold_m and kept.num_valid == result.kept.num_valid
    clusters = dbp.dbscan(kept, options=options.dbscan)
    assert np.array_equal(clusters.labels, result.clusters.labels)
    regions = dbp.describe_regions(kept, clusters)
    assert [r.num_pixels for r in regions] == [r.num_pixels for r in result.regions]
    assert np.array_equal(dbp.label_image(kept, clusters), result.labels)
    candidates = dbp.generate_candidates(regions, options.candidates)
    ddi = dbp.ddi(arc["depth"], options.ddi)
    assert np.array_equal(ddi, result.ddi)
    scored = dbp.evaluate(ddi, regions, candidates, arc["intrinsics"].fx, options.evaluator)
    assert [s.terms.e for s in scored] == [s.terms.e for s in result.candidates]
    assert [s.candidate.angle_deg for s in scored] == [s.candidate.angle_deg for s in result.candidates]
    # The best candidate's profile evaluated alone gives its terms.
    best = scored[0]
    profile = dbp.sample_profile(ddi, best.candidate.center_px, best.candidate.angle_deg,
                                 best.x_l_px, options.evaluator.sample_step_px)
    terms = dbp.evaluate_profile(profile, best.x_l_px, options.evaluator)
    assert terms.e == best.terms.e and terms.num_samples == len(profile.t_px)
    region = regions[best.candidate.region_index]
    assert dbp.reach_depth(region, options.reach) >= region.max_depth_m
    modified = dbp.modify_grasp(result.labels, region, best.candidate.center_px,
                                best.candidate.angle_deg, arc["intrinsics"].fx, options.modifier)
    assert 0 < modified.width_m <= options.modifier.max_opening_m


def test_results_are_views_of_their_owner(arc):
    kept = dbp.filter_depth(arc["depth"], roi=ARC_ROI)
    a, b = kept.pixels, kept.pixels
    assert a.dtype == np.int32 and a.shape == (len(kept), 2)
    assert np.shares_memory(a, b) and np.shares_memory(kept.depth_m, kept.depth_m)
    clusters = dbp.dbscan(kept)
    assert np.shares_memory(clusters.labels, clusters.labels)
    r = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI)
    assert np.shares_memory(r.labels, r.labels) and np.shares_memory(r.ddi, r.ddi)
    del r, kept  # the views keep their buffers alive
    assert a.sum() > 0 and clusters.labels.size == a.shape[0]


def test_dbscan_on_points():
    blob = [(u, v) for u in range(5) for v in range(5)]
    other = [(u + 40, v + 40) for u, v in blob]
    points = np.array(blob + other + [(100, 5)], np.int32)
    c = dbp.dbscan(points, 120, 60, dbp.DbscanOptions(eps_px=1.5, min_samples=3))
    assert c.num_clusters == 2 and c.num_noise == 1
    assert set(c.labels[:25]) == {0} and set(c.labels[25:50]) == {1} and c.labels[50] == -1
    with pytest.raises(TypeError, match=r"points: expected integer pixel coordinates"):
        dbp.dbscan(points.astype(np.float32), 120, 60)
    with pytest.raises(TypeError, match=r"width and height are required"):
        dbp.dbscan(points)
    with pytest.raises(ValueError, match=r"dbscan.points\[50\]"):
        dbp.dbscan(points, 100, 60)


def test_stage_argument_errors(arc):
    with pytest.raises(TypeError, match=r"options: expected DepthFilterOptions or None"):
        dbp.filter_depth(arc["depth"], options=dbp.DbscanOptions())
    with pytest.raises(TypeError, match=r"pixels: expected dbp.PixelSet"):
        dbp.describe_regions(np.zeros((3, 2)), dbp.dbscan(dbp.filter_depth(arc["depth"])))
    with pytest.raises(ValueError, match=r"dbscan.eps_px"):
        dbp.dbscan(dbp.filter_depth(arc["depth"]), options=_bad(dbp.DbscanOptions(), "eps_px", 0.0))
    with pytest.raises(ValueError, match=r"ddi.window"):
        dbp.ddi(arc["depth"], _bad(dbp.DdiOptions(), "window", 2))


def _bad(options, field, value):
    setattr(options, field, value)  # assignments are checked when the options are used
    return options


def test_width_index_is_eq_4():
    c, xl = 80.0, 200.0
    assert dbp.width_index(c, c, xl) == 1.0
    assert math.isclose(dbp.width_index(40.0, c, xl), -math.log(40.0 / c) + 1)
    assert math.isclose(dbp.width_index(120.0, c, xl), 2 ** (120.0 / c) - 1)
    assert dbp.width_index(0.0, c, xl) == math.inf and dbp.width_index(250.0, c, xl) == math.inf


def test_gmm_fits_separated_clusters():
    rng = np.random.default_rng(1)
    points = np.vstack([rng.normal((0, 0), 0.5, (200, 2)), rng.normal((10, 5), 0.5, (200, 2))])
    fit = dbp.fit_gmm_2d(points, 2)
    means = sorted(tuple(np.round(c.mean)) for c in fit.components)
    assert means == [(0.0, 0.0), (10.0, 5.0)]
    assert fit.iterations >= 1 and len(fit.log_likelihood_history) == fit.iterations + 1
    assert np.all(np.diff(fit.log_likelihood_history) > -1e-9)
    with pytest.raises(ValueError, match=r"\bk\b"):
        dbp.fit_gmm_2d(points, 0)


def test_overlay_and_files(arc, tmp_path):
    r = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI, background=arc["background"],
                 top=3)
    image = dbp.draw_overlay(arc["depth"], arc["intrinsics"], r, top_n=3)
    assert image.shape == arc["depth"].shape + (3,) and image.dtype == np.uint8
    plain = dbp.draw_overlay(arc["depth"], arc["intrinsics"], dbp.PlanResult.from_grasps([]))
    assert (image != plain).any(axis=2).sum() > 100  # the grasps and clusters are drawn
    dbp.save_png(tmp_path / "o.png", image)
    assert (tmp_path / "o.png").stat().st_size > 0
    dbp.save_npy(tmp_path / "d.npy", arc["depth"])
    assert np.array_equal(np.load(tmp_path / "d.npy"), arc["depth"])
    with pytest.raises(dbp.IoError, match=r"nothing.png"):
        dbp.load_depth(tmp_path / "nothing.png")
