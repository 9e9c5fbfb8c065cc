"""dbp.plan against `dbp plan`: the same JSON bytes (timings aside), the same refusals."""
import json
import re

import numpy as np
import pytest

import dbp
from conftest import ARC, ARC_ROI, ARC_SCALE, run_cli

ROI_TEXT = ",".join(str(v) for v in ARC_ROI)


def without_timings(text):
    """The JSON text with every number of the "timing_ms" object replaced by 0."""
    start = text.index('"timing_ms": {')
    end = text.index("}", start)
    block = re.sub(r"(: )[-0-9.e+]+", r"\g<1>0", text[start:end])
    return text[:start] + block + text[end:]


def cli_json(cli, tmp_path, *extra, expect=0):
    out = tmp_path / "plan.json"
    run_cli([cli, "plan", "--depth", ARC / "depth.png", "--depth-scale", ARC_SCALE,
             "--intrinsics", ARC / "intrinsics.txt", "--background", ARC / "background.png",
             "--roi", ROI_TEXT, "--json", out, *extra], expect=expect)
    return out.read_text()


@pytest.mark.parametrize("method,seed,top", [("dbp", None, 3), ("pca", None, 2),
                                             ("random", 7, 5), ("dbp", None, 1)])
def test_to_json_is_what_the_cli_writes(cli, tmp_path, arc, method, seed, top):
    extra = ["--top", top, "--method", method] + (["--seed", seed] if seed is not None else [])
    expected = cli_json(cli, tmp_path, *extra)
    result = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI, background=arc["background"],
                      method=method, seed=seed, top=top)
    assert result.status == "ok"
    assert without_timings(result.to_json()) == without_timings(expected)
    assert json.loads(result.to_json())["timing_ms"].keys() == json.loads(expected)["timing_ms"].keys()


def test_every_input_form_gives_the_same_plan(arc):
    """float32 metres, float64, uint16 units with depth_scale, a non-contiguous view, big-endian
    bytes; intrinsics as dbp.Intrinsics, a 3x3 K or a dict."""
    reference = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI,
                         background=arc["background"], top=3).to_json()
    units = np.round(arc["depth"] / ARC_SCALE).astype(np.uint16)
    assert np.array_equal(units.astype(np.float32) * np.float32(ARC_SCALE) > 0, arc["depth"] > 0)
    k = arc["intrinsics"]
    wide = np.zeros((arc["depth"].shape[0], arc["depth"].shape[1] * 2), np.float32)
    wide[:, ::2] = arc["depth"]
    forms = {
        "float64": dict(depth=arc["depth"].astype(np.float64)),
        "uint16": dict(depth=units, depth_scale=ARC_SCALE,
                       background=np.round(arc["background"] / ARC_SCALE).astype(np.uint16)),
        "strided": dict(depth=wide[:, ::2]),
        "big-endian": dict(depth=arc["depth"].astype(">f4")),
        "K": dict(intrinsics=arc["K"]),
        "dict": dict(intrinsics={"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy}),
        "(H, W, 1)": dict(depth=arc["depth"][:, :, None]),
    }
    for name, form in forms.items():
        args = dict(depth=arc["depth"], intrinsics=arc["intrinsics"],
                    background=arc["background"])
        args.update(form)
        got = dbp.plan(args.pop("depth"), args.pop("intrinsics"), roi=ARC_ROI, top=3, **args)
        assert without_timings(got.to_json()) == without_timings(reference), name


def test_result_fields_and_diagnostics(arc):
    r = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI, background=arc["background"],
                 top=2)
    doc = json.loads(r.to_json())
    assert r.ok and r.status == "ok" and r.message == "" and r.method == "dbp"
    assert len(r.grasps) == 2 and r.total_grasps >= 2
    assert set(r.timing_ms) >= {"filter", "dbscan", "ddi", "evaluate", "total"}
    k = arc["intrinsics"]
    for g, d in zip(r.grasps, doc["grasps"]):
        assert g.center_px.shape == (2,) and g.position_m.shape == (3,)
        assert np.allclose(g.rotation @ g.rotation.T, np.eye(3))
        assert np.allclose(g.rotation[:, 2], [0, 0, 1])  # approach along +z_C
        # p_CG is the centre back-projected at reach depth (pinhole model, written out here).
        u, v = g.center_px
        z = g.reach_depth_m
        assert np.allclose(g.position_m, [(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z])
        assert list(g.center_px) == d["center_px"] and g.score == d["score"]
        assert g.terms.e == d["terms"]["e"] and list(g.terms.p) == d["terms"]["p"]
    h, w = arc["depth"].shape
    assert r.labels.shape == (h, w) and r.labels.dtype == np.int32
    assert r.ddi.shape == (h, w) and r.ddi.dtype == np.float32 and (r.ddi >= 0).all()
    assert r.kept_mask.dtype == np.uint8
    assert int((r.kept_mask > 0).sum()) == doc["counts"]["kept"] == len(r.kept)
    assert r.labels.max() + 1 == doc["counts"]["clusters"] == r.clusters.num_clusters
    assert len(r.candidates) == doc["counts"]["candidates"]
    # The label image marks exactly the clustered kept pixels.
    kept = r.kept.pixels
    assert ((r.labels >= 0) <= (r.kept_mask > 0)).all()
    assert (r.labels[kept[:, 1], kept[:, 0]] == r.clusters.labels).all()


def test_no_grasp_has_the_cli_reason(cli, tmp_path, arc):
    empty = np.zeros((48, 64), np.float32)
    dbp.save_npy(tmp_path / "empty.npy", empty)
    (tmp_path / "k.txt").write_text("50 0 32 0 50 24 0 0 1\n")
    status, _, err = run_cli([cli, "plan", "--depth", tmp_path / "empty.npy", "--intrinsics",
                              tmp_path / "k.txt"])
    assert status == 3
    k = [[50, 0, 32], [0, 50, 24], [0, 0, 1]]
    r = dbp.plan(empty, k)
    assert r.status == "no_grasp" and not r.ok and r.grasps == []
    assert r.message and f"dbp: no grasp: {r.message}" in err
    # NaN, inf and negative readings are "no reading" too.
    for value in (np.nan, np.inf, -1.0):
        assert dbp.plan(np.full((48, 64), value, np.float32), k).status == "no_grasp"


def test_avoid_moves_the_grasp_away(arc):
    args = dict(roi=ARC_ROI, background=arc["background"])
    first = dbp.plan(arc["depth"], arc["intrinsics"], **args).grasps[0]
    for avoid in ([dbp.AvoidPlace(first.position_m, 0.02)],
                  [{"p_C": first.position_m, "radius_m": 0.02}],
                  [(first.position_m, 0.02)]):
        g = dbp.plan(arc["depth"], arc["intrinsics"], avoid=avoid, **args).grasps[0]
        assert np.linalg.norm(g.position_m[:2] - first.position_m[:2]) >= 0.02


def cli_error(cli, *args):
    status, _, err = run_cli([cli, "plan", *args])
    assert status == 2, err
    return err


def test_bad_arrays_are_refused(arc):
    k = arc["intrinsics"]
    d = arc["depth"]
    cases = [
        (TypeError, r"depth: dtype int32 is not supported", dict(depth=d.astype(np.int32))),
        (TypeError, r"depth: dtype float16", dict(depth=d.astype(np.float16))),
        (ValueError, r"depth: expected shape \(H, W\) or \(H, W, 1\), got \(480, 640, 3\)",
         dict(depth=np.zeros((480, 640, 3), np.float32))),
        (ValueError, r"depth: expected shape .* got \(640,\)", dict(depth=np.zeros(640, np.float32))),
        (ValueError, r"depth: the image is empty, shape \(0, 5\)",
         dict(depth=np.zeros((0, 5), np.float32))),
        (TypeError, r"depth: expected .* got None", dict(depth=None)),
        (TypeError, r"depth: dtype <U1 is not supported", dict(depth=[["a"]])),
        (TypeError, r"depth: expected .* an array of Python objects", dict(depth=[[1, None]])),
        (TypeError, r"mask: dtype float32 is not supported",
         dict(mask=np.ones(d.shape, np.float32))),
        (ValueError, r"mask is 10x10 but the depth image is 640x480",
         dict(mask=np.ones((10, 10), np.uint8))),
        (ValueError, r"background is 64x48 but the depth image is 640x480",
         dict(background=np.ones((48, 64), np.float32))),
        (ValueError, r"depth_scale: expected a finite number > 0 \[m per unit\], got 0",
         dict(depth=d.astype(np.uint16), depth_scale=0.0)),
        (ValueError, r"intrinsics\[0\]\[1\] \(skew\) = 2, expected 0",
         dict(intrinsics=[[k.fx, 2, k.cx], [0, k.fy, k.cy], [0, 0, 1]])),
        (ValueError, r"intrinsics: bottom row of K is 0 0 2, expected 0 0 1",
         dict(intrinsics=[[k.fx, 0, k.cx], [0, k.fy, k.cy], [0, 0, 2]])),
        (ValueError, r"intrinsics: expected a 3x3 matrix K, got shape \(2, 2\)",
         dict(intrinsics=np.eye(2))),
        (ValueError, r"intrinsics\[0\]\[0\] \(fx\) = nan, expected a finite number",
         dict(intrinsics=[[np.nan, 0, 1], [0, 1, 1], [0, 0, 1]])),
        (ValueError, r"intrinsics.fx", dict(intrinsics={"fx": -1.0, "fy": 1, "cx": 0, "cy": 0})),
        (ValueError, r"intrinsics: unknown key 'f'", dict(intrinsics={"f": 1.0})),
        (ValueError, r"intrinsics: missing key 'cy'",
         dict(intrinsics={"fx": 1.0, "fy": 1, "cx": 0})),
        (ValueError, r"depth is 640x480 but intrinsics is for a 320x240 image",
         dict(intrinsics=dbp.Intrinsics(fx=1, fy=1, cx=0, cy=0, width=320, height=240))),
        (ValueError, r"avoid\[0\].radius_m must be in \(0, 1\] m, got 2",
         dict(avoid=[([0, 0, 0.5], 2.0)])),
        (TypeError, r"avoid: expected a list", dict(avoid=3)),
    ]
    for error, pattern, bad in cases:
        args = dict(depth=d, intrinsics=k)
        args.update(bad)
        with pytest.raises(error, match=pattern):
            dbp.plan(args.pop("depth"), args.pop("intrinsics"), **args)


def test_bad_arguments_get_the_cli_messages(cli, tmp_path, arc):
    base = ["--depth", ARC / "depth.png", "--depth-scale", ARC_SCALE, "--intrinsics",
            ARC / "intrinsics.txt"]
    d, k = arc["depth"], arc["intrinsics"]

    err = cli_error(cli, *base, "--roi", "0,0,700,10")
    with pytest.raises(ValueError) as e:
        dbp.plan(d, k, roi=(0, 0, 700, 10))
    tail = ": must satisfy 0 <= u0 < u1 <= 640 and 0 <= v0 < v1 <= 480 (the depth image is 640x480)"
    assert tail in err and str(e.value) == "roi (0, 0, 700, 10)" + tail

    err = cli_error(cli, *base, "--method", "nonsense")
    with pytest.raises(ValueError) as e:
        dbp.plan(d, k, method="nonsense")
    assert str(e.value).replace("method", "--method", 1) in err

    config = tmp_path / "bad.yaml"
    config.write_text("dbscan:\n  eps_px: -1\n")
    err = cli_error(cli, *base, "--config", config)
    with pytest.raises(ValueError) as e:
        dbp.plan(d, k, config=config)
    assert str(e.value) in err and "dbscan.eps_px" in str(e.value) and "-1" in str(e.value)
    with pytest.raises(ValueError, match=r"dbscan.eps_px must be in \(0, 100\], got -1"):
        dbp.plan(d, k, config={"dbscan": {"eps_px": -1}})
    with pytest.raises(ValueError, match=r"dbscan.nonsense"):
        dbp.plan(d, k, config={"dbscan": {"nonsense": 1}})

    missing = tmp_path / "missing.yaml"
    err = cli_error(cli, *base, "--config", missing)
    with pytest.raises(dbp.IoError) as e:
        dbp.plan(d, k, config=str(missing))
    assert isinstance(e.value, OSError) and str(e.value) in err and str(missing) in str(e.value)

    with pytest.raises(ValueError, match=r"top: expected an integer >= 1, got 0"):
        dbp.plan(d, k, top=0)
    assert "--top: expected an integer >= 1, got 0" in cli_error(cli, *base, "--top", "0")
    with pytest.raises(ValueError, match=r"seed: expected an integer in \[0, 2\^64 - 1\], got -1"):
        dbp.plan(d, k, seed=-1)
    with pytest.raises(TypeError, match=r"seed: expected an integer .* got 'x'"):
        dbp.plan(d, k, seed="x")
    with pytest.raises(TypeError, match=r"config: expected None, a dict"):
        dbp.plan(d, k, config=3)
    with pytest.raises(TypeError, match=r"roi: expected \(u0, v0, u1, v1\)"):
        dbp.plan(d, k, roi="0,0,1,1")


def test_config_forms_agree_with_the_cli(cli, tmp_path, arc):
    config = tmp_path / "c.yaml"
    config.write_text("method: pca\ndbscan: {eps_px: 6, min_samples: 4}\n")
    expected = cli_json(cli, tmp_path, "--config", config, "--top", 2)
    options = dbp.PlannerOptions(method="pca", dbscan=dbp.DbscanOptions(eps_px=6, min_samples=4))
    for form in (config, str(config), {"method": "pca", "dbscan": {"eps_px": 6, "min_samples": 4}},
                 options, dbp.PlannerOptions.from_yaml(config.read_text())):
        got = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI,
                       background=arc["background"], config=form, top=2)
        assert without_timings(got.to_json()) == without_timings(expected), repr(form)
    # method= wins over the config's method, as --method does.
    got = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI, background=arc["background"],
                   config=config, method="dbp", top=2)
    assert got.method == "dbp"


def test_a_mask_of_the_roi_gives_the_roi_plan(arc):
    u0, v0, u1, v1 = ARC_ROI
    expected = dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI,
                        background=arc["background"], top=3).to_json()
    inside = np.zeros(arc["depth"].shape, bool)
    inside[v0:v1, u0:u1] = True
    for mask in (inside, inside.astype(np.uint8) * 255, np.asfortranarray(inside)):
        got = dbp.plan(arc["depth"], arc["intrinsics"], mask=mask, background=arc["background"],
                       top=3).to_json()
        assert without_timings(got) == without_timings(expected)
