"""USD import and export (``converters/usd.py``).

The input stages are authored here with ``pxr`` directly, not by the exporter under
test, and the expected positions are worked out by hand (rotations, fan
triangulation, linear blend skinning in numpy); the exporter's files are checked with
USD's own validators and read back through ``pxr`` directly.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from meshseq_format.errors import InputFormatError, InvalidOptionsError, UnavailableError
from meshseq_format.model import MeshSequence, SubMesh

from tests.conftest import python_module

python_module("pxr", "usd-core (pip install 'meshseq[usd]')")
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, UsdValidation, Vt  # noqa: E402

from meshseq_converters import usd  # noqa: E402

TRIANGLE = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]


def _stage(path, start=None, end=None, tcps=24.0):
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(tcps)
    if start is not None:
        stage.SetStartTimeCode(start)
        stage.SetEndTimeCode(end)
    return stage


def _mesh(stage, path, points, counts=(3,), indices=(0, 1, 2)):
    mesh = UsdGeom.Mesh.Define(stage, path)
    if points is not None:
        mesh.GetPointsAttr().Set(points)
    mesh.GetFaceVertexCountsAttr().Set(list(counts))
    mesh.GetFaceVertexIndicesAttr().Set(list(indices))
    return mesh


def _rot_z(degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


# ------------------------------------------------------------------------------ import


def test_time_sampled_points_are_sampled_at_every_time_code(tmp_path):
    path = tmp_path / "points.usda"
    stage = _stage(path, 0, 2)
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = _mesh(stage, "/Root/Tri", None)
    mesh.GetPointsAttr().Set(TRIANGLE, 0)
    mesh.GetPointsAttr().Set([(0.0, 0.0, 2.0), (3.0, 0.0, 0.0), (0.0, 1.0, 0.0)], 2)
    stage.Save()

    seq = usd.load(path)
    expected = np.array([TRIANGLE,
                         [(0, 0, 1), (2, 0, 0), (0, 1, 0)],   # halfway: USD interpolates linearly
                         [(0, 0, 2), (3, 0, 0), (0, 1, 0)]], dtype=np.float32)
    np.testing.assert_array_equal(seq.positions, expected)
    np.testing.assert_array_equal(seq.faces, [[0, 1, 2]])
    assert seq.fps == 24.0 and seq.times is None and seq.name == "points"
    assert seq.submeshes == (SubMesh("Tri", 0, 3, 0, 1, "/Root/Tri"),)


def test_animated_transforms_give_world_positions_and_fps_resamples(tmp_path):
    path = tmp_path / "xform.usda"
    stage = _stage(path, 0, 2, tcps=10.0)
    outer = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(outer.GetPrim())
    translate = outer.AddTranslateOp()
    translate.Set(Gf.Vec3d(0, 0, 0), 0)
    translate.Set(Gf.Vec3d(4, 0, 0), 2)
    inner = UsdGeom.Xform.Define(stage, "/World/Spin")
    rotate = inner.AddRotateZOp()
    rotate.Set(0.0, 0)
    rotate.Set(180.0, 2)
    _mesh(stage, "/World/Spin/Tri", TRIANGLE)
    stage.Save()

    local = np.array(TRIANGLE)
    seq = usd.load(path)
    assert seq.n_frames == 3 and seq.fps == 10.0
    for t in range(3):
        world = local @ _rot_z(90.0 * t).T + [2.0 * t, 0, 0]   # translate(rotateZ(p))
        np.testing.assert_allclose(seq.positions[t], world, atol=1e-6)

    # 20 fps over 0.2 s: 5 frames at time codes 0, 0.5, 1, 1.5, 2
    fine = usd.load(path, fps=20)
    assert fine.n_frames == 5 and fine.fps == 20.0
    for i, code in enumerate((0, 0.5, 1, 1.5, 2)):
        world = local @ _rot_z(90.0 * code).T + [2.0 * code, 0, 0]
        np.testing.assert_allclose(fine.positions[i], world, atol=1e-6)


def test_polygons_are_fan_triangulated_and_left_handed_meshes_reversed(tmp_path):
    path = tmp_path / "polys.usda"
    stage = _stage(path)
    points = [(float(i), float(i * i % 5), 0.0) for i in range(9)]
    _mesh(stage, "/Polys", points, counts=(4, 5), indices=(0, 1, 2, 3, 4, 5, 6, 7, 8))
    left = _mesh(stage, "/Left", points[:4], counts=(4,), indices=(3, 2, 1, 0))
    left.GetOrientationAttr().Set(UsdGeom.Tokens.leftHanded)
    stage.Save()

    seq = usd.load(path)
    assert seq.n_frames == 1 and seq.times is None
    np.testing.assert_array_equal(seq.faces, [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [4, 7, 8],
                                              # /Left: fan (3,2,1), (3,1,0), reversed, offset by 9
                                              [10, 11, 12], [9, 10, 12]])
    assert [s.name for s in seq.submeshes] == ["Polys", "Left"]


def test_several_meshes_depth_first_with_instances_purposes_and_visibility(tmp_path):
    path = tmp_path / "scene.usda"
    stage = _stage(path)
    root = UsdGeom.Xform.Define(stage, "/Scene")
    stage.SetDefaultPrim(root.GetPrim())
    proto = UsdGeom.Xform.Define(stage, "/Proto")
    _mesh(stage, "/Proto/Leaf", [(0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)])
    _mesh(stage, "/Scene/A", TRIANGLE)
    group = UsdGeom.Xform.Define(stage, "/Scene/Group")
    group.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
    _mesh(stage, "/Scene/Group/B", TRIANGLE)
    guide = _mesh(stage, "/Scene/Group/Guide", TRIANGLE)
    guide.GetPurposeAttr().Set(UsdGeom.Tokens.guide)
    render = _mesh(stage, "/Scene/Render", TRIANGLE)
    render.GetPurposeAttr().Set(UsdGeom.Tokens.render)
    proxy = _mesh(stage, "/Scene/Proxy", TRIANGLE)
    proxy.GetPurposeAttr().Set(UsdGeom.Tokens.proxy)
    hidden = _mesh(stage, "/Scene/Hidden", TRIANGLE)
    hidden.MakeInvisible()
    for name, x in (("I1", 10.0), ("I2", 20.0)):
        instance = UsdGeom.Xform.Define(stage, f"/Scene/{name}")
        instance.GetPrim().GetReferences().AddInternalReference(proto.GetPath())
        instance.GetPrim().SetInstanceable(True)
        instance.AddTranslateOp().Set(Gf.Vec3d(x, 0, 0))
    _mesh(stage, "/Scene/C", TRIANGLE)
    stage.Save()

    seq = usd.load(path)
    assert [s.mesh_name for s in seq.submeshes] == [
        "/Scene/A", "/Scene/Group/B", "/Scene/Proxy", "/Scene/I1/Leaf", "/Scene/I2/Leaf", "/Scene/C"]
    np.testing.assert_array_equal(seq.positions[0, 3:6], np.array(TRIANGLE) + [0, 0, 5])
    np.testing.assert_array_equal(seq.positions[0, 12:15],
                                  [(20, 0, 0), (20, 0, 1), (20, 1, 0)])
    np.testing.assert_array_equal(seq.faces[1], [3, 4, 5])

    only_group = usd.load(path, prim="/Scene/Group")
    assert [s.name for s in only_group.submeshes] == ["B"]


def _skinned_stage(path):
    """A two-joint arm under a translated SkelRoot: joint 'a' at the origin, joint
    'a/b' one unit up; at time code 1 joint a moves +0.5 in x and joint b turns 90
    degrees about z."""
    stage = _stage(path, 0, 1)
    root = UsdSkel.Root.Define(stage, "/Char")
    stage.SetDefaultPrim(root.GetPrim())
    UsdGeom.Xformable(root.GetPrim()).AddTranslateOp().Set(Gf.Vec3d(0, 0, 2))
    skeleton = UsdSkel.Skeleton.Define(stage, "/Char/Skel")
    joints = ["a", "a/b"]
    skeleton.CreateJointsAttr(joints)
    bind = [Gf.Matrix4d(1), Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1, 0))]
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray(bind))
    anim = UsdSkel.Animation.Define(stage, "/Char/Skel/Anim")
    anim.CreateJointsAttr(joints)
    anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([(0, 0, 0), (0, 1, 0)]), 0)
    anim.GetTranslationsAttr().Set(Vt.Vec3fArray([(0.5, 0, 0), (0, 1, 0)]), 1)
    half = math.sqrt(0.5)
    anim.CreateRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(1), Gf.Quatf(1)]), 0)
    anim.GetRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(1), Gf.Quatf(half, 0, 0, half)]), 1)
    anim.CreateScalesAttr().Set(Vt.Vec3hArray([(1, 1, 1), (1, 1, 1)]))
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    points = [(0.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 2.0, 0.0)]
    mesh = _mesh(stage, "/Char/Arm", points)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 2).Set([0, 0, 0, 1, 1, 1])
    binding.CreateJointWeightsPrimvar(False, 2).Set([1.0, 0.0, 0.5, 0.5, 0.0, 1.0])
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    stage.Save()
    return np.array(points), np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])


def test_usdskel_skinning_matches_a_hand_linear_blend(tmp_path):
    path = tmp_path / "skin.usda"
    points, weights = _skinned_stage(path)

    def affine(rotation, translation):
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = rotation, translation
        return m

    bind = [affine(np.eye(3), [0, 0, 0]), affine(np.eye(3), [0, 1, 0])]
    poses = {0: (affine(np.eye(3), [0, 0, 0]), affine(np.eye(3), [0, 1, 0])),
             1: (affine(np.eye(3), [0.5, 0, 0]), affine(_rot_z(90), [0, 1, 0]))}
    seq = usd.load(path)
    assert seq.n_frames == 2
    homogeneous = np.c_[points, np.ones(3)]
    for t, (local_a, local_b) in poses.items():
        skel = [local_a, local_a @ local_b]           # joint transforms in skeleton space
        blended = sum(weights[:, [j]] * (homogeneous @ (skel[j] @ np.linalg.inv(bind[j])).T)
                      for j in range(2))
        expected = blended[:, :3] + [0, 0, 2]          # the SkelRoot's translation
        np.testing.assert_allclose(seq.positions[t], expected, atol=1e-6)
    # the turn at t=1 moves the tip: it is not the rest pose
    assert np.abs(seq.positions[1, 2] - seq.positions[0, 2]).max() > 0.5


def test_time_range_comes_from_samples_when_the_stage_has_none(tmp_path):
    path = tmp_path / "norange.usda"
    stage = _stage(path, tcps=30.0)
    mesh = _mesh(stage, "/Tri", None)
    for code in (3.0, 5.0):
        mesh.GetPointsAttr().Set([(code, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)], code)
    stage.Save()
    seq = usd.load(path)
    assert seq.n_frames == 3
    np.testing.assert_array_equal(seq.positions[:, 0, 0], [3, 4, 5])
    np.testing.assert_allclose(seq.times, np.array([3, 4, 5]) / 30.0)


@pytest.mark.parametrize("case, error, words", [
    ("not-usd", InputFormatError, r"bad.usda: cannot open it as USD \(.*Expected \)"),
    ("no-mesh", InputFormatError, "no visible mesh under"),
    ("bad-prim", InvalidOptionsError, "absolute prim path"),
    ("missing-prim", InputFormatError, "no prim at /Nope"),
    ("topology", InputFormatError, "sum to 4"),
    ("changing-topology", InputFormatError, "topology changes"),
    ("changing-points", InputFormatError, "4 points at time code 1"),
    ("alembic", UnavailableError, "Alembic"),
    ("missing", InputFormatError, "no such file"),
])
def test_bad_files_raise_one_library_error(tmp_path, case, error, words):
    options = {}
    path = tmp_path / "bad.usda"
    if case == "not-usd":
        path.write_text("#usda 1.0\n( this is not usd\n")
    elif case == "no-mesh":
        _stage(path).Save()
    elif case in ("bad-prim", "missing-prim"):
        stage = _stage(path)
        _mesh(stage, "/Tri", TRIANGLE)
        stage.Save()
        options["prim"] = "relative/path" if case == "bad-prim" else "/Nope"
    elif case == "topology":
        stage = _stage(path)
        _mesh(stage, "/Tri", TRIANGLE, counts=(4,), indices=(0, 1, 2))
        stage.Save()
    elif case in ("changing-topology", "changing-points"):
        stage = _stage(path, 0, 1)
        mesh = _mesh(stage, "/Tri", None)
        mesh.GetPointsAttr().Set(TRIANGLE, 0)
        if case == "changing-topology":
            mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2], 0)
            mesh.GetFaceVertexIndicesAttr().Set([0, 2, 1], 1)
        else:
            mesh.GetPointsAttr().Set(TRIANGLE + [(1.0, 1.0, 0.0)], 1)
        stage.Save()
    elif case == "alembic":
        path = tmp_path / "cache.abc"
        path.write_bytes(b"Ogawa\0\0\0")
    else:
        path = tmp_path / "absent.usd"
    with pytest.raises(error, match=words):
        usd.load(path, **options)


# ------------------------------------------------------------------------------ export


def _sequence(n_frames=4) -> MeshSequence:
    rng = np.random.default_rng(7)
    base = rng.normal(size=(7, 3)).astype(np.float32)
    motion = rng.normal(scale=0.1, size=(n_frames, 1, 3)).astype(np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    return MeshSequence(base + np.cumsum(motion, axis=0), faces, fps=25.0, name="two parts",
                        submeshes=(SubMesh("body", 0, 4, 0, 2), SubMesh("body", 4, 3, 2, 1)))


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usd", ".usdz"])
def test_export_is_validator_clean_and_reads_back_exactly_through_pxr(tmp_path, suffix):
    seq = _sequence()
    path = tmp_path / f"out{suffix}"
    usd.save(seq, path)
    assert sorted(os.listdir(tmp_path)) == [path.name]       # no staging left behind

    stage = Usd.Stage.Open(str(path))
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    assert [(e.GetName(), e.GetMessage()) for e in errors] == []
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 25.0 and stage.GetFramesPerSecond() == 25.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 3.0)
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/two_parts")
    meshes = [UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert [m.GetPath().name for m in meshes] == ["body", "body_1"]
    for mesh, (vertices, faces) in zip(meshes, ((slice(0, 4), [[0, 1, 2], [0, 2, 3]]),
                                                (slice(4, 7), [[0, 1, 2]])), strict=True):
        assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
        assert list(mesh.GetFaceVertexCountsAttr().Get()) == [3] * len(faces)
        assert list(mesh.GetFaceVertexIndicesAttr().Get()) == list(np.ravel(faces))
        assert mesh.GetPointsAttr().GetTimeSamples() == [0.0, 1.0, 2.0, 3.0]
        for t in range(seq.n_frames):
            points = np.asarray(mesh.GetPointsAttr().Get(t))
            np.testing.assert_array_equal(points, seq.positions[t, vertices])
            extent = np.asarray(mesh.GetExtentAttr().Get(t))
            np.testing.assert_array_equal(extent, [points.min(axis=0), points.max(axis=0)])


def test_export_keeps_explicit_frame_times_as_time_codes(tmp_path):
    seq = _sequence()
    timed = MeshSequence(seq.positions, seq.faces, fps=25.0, times=0.5 + np.arange(4) / 25.0)
    path = tmp_path / "timed.usdc"
    usd.save(timed, path)
    back = usd.load(path)
    np.testing.assert_array_equal(back.positions, timed.positions)
    np.testing.assert_allclose(back.times, timed.times, rtol=0, atol=1e-12)


def test_export_refuses_other_suffixes(tmp_path):
    with pytest.raises(InvalidOptionsError, match="a USD file ends in"):
        usd.save(_sequence(), tmp_path / "out.abc")


def test_usd_to_msq_to_usd_is_lossless_on_the_grid(tmp_path):
    import meshseq_format as ms

    source = _sequence(12)
    usd.save(source, tmp_path / "source.usdc")
    seq = usd.load(tmp_path / "source.usdc")
    decoded = ms.decode(ms.encode(seq, ms.EncodeOptions(bits=12)))
    step = float(np.ptp(seq.positions[0], axis=0).max()) / ((1 << 12) - 1)
    assert np.abs(decoded.positions - seq.positions).max() <= step / 2 + 1e-6
    usd.save(decoded, tmp_path / "decoded.usda")
    again = usd.load(tmp_path / "decoded.usda")
    np.testing.assert_array_equal(again.positions, decoded.positions)
    np.testing.assert_array_equal(again.faces, decoded.faces)


@pytest.mark.parametrize("sample", ["gltf/CesiumMan/CesiumMan.glb", "seq/samba/samba.obj.tar.xz"])
def test_real_sequences_through_usd_and_back_are_exact(tmp_path, shared, sample):
    import meshseq_converters

    seq = meshseq_converters.load(shared(sample))
    usd.save(seq, tmp_path / "back.usdc")
    back = usd.load(tmp_path / "back.usdc")
    np.testing.assert_array_equal(back.positions, seq.positions)
    np.testing.assert_array_equal(back.faces, seq.faces)
    assert back.fps == seq.fps and (back.times is None) == (seq.times is None)
    np.testing.assert_allclose(back.frame_times(), seq.frame_times(), rtol=0, atol=1e-12)
    assert [(s.vertex_start, s.vertex_count) for s in back.submeshes] == \
        [(s.vertex_start, s.vertex_count) for s in seq.submeshes or [SubMesh("", 0, seq.n_vertices, 0, 0)]]


def test_command_line_reads_and_writes_usd(tmp_path, capsys):
    import meshseq
    from meshseq.cli import main

    path = tmp_path / "scene.usda"
    stage = _stage(path, 0, 2)
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    for name, z in (("A", 0.0), ("B", 1.0)):
        mesh = _mesh(stage, f"/Root/{name}", None)
        for code in (0, 2):
            mesh.GetPointsAttr().Set([(code, 0.0, z), (1.0, 0.0, z), (0.0, 1.0, z)], code)
    stage.Save()

    assert main(["encode", str(path), "-o", str(tmp_path / "b.msq"), "--prim", "/Root/B"]) == 0
    assert main(["decode", str(tmp_path / "b.msq"), "-o", str(tmp_path / "b.usdc")]) == 0
    assert main(["convert", str(path), str(tmp_path / "all.usdc")]) == 0
    capsys.readouterr()
    only_b = meshseq.load(tmp_path / "b.usdc")
    np.testing.assert_allclose(only_b.positions[:, :, 2], 1.0)
    np.testing.assert_allclose(only_b.positions[:, 0, 0], [0, 1, 2], atol=2 / 4095)
    everything = meshseq.load(tmp_path / "all.usdc")
    np.testing.assert_array_equal(everything.positions, usd.load(path).positions)
    assert [s.name for s in everything.submeshes] == ["A", "B"]

    assert main(["convert", str(tmp_path / "b.msq"), str(tmp_path / "x.usda"), "--prim", "/Root"]) == 2
    assert "prim do not apply to msq input" in capsys.readouterr().err


def test_usdskel_blend_shapes_are_applied_before_skinning(tmp_path):
    path = tmp_path / "shapes.usda"
    stage = _stage(path, 0, 2)
    root = UsdSkel.Root.Define(stage, "/Face")
    stage.SetDefaultPrim(root.GetPrim())
    skeleton = UsdSkel.Skeleton.Define(stage, "/Face/Skel")
    skeleton.CreateJointsAttr(["j"])
    lifted = Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 0, 3))
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1)]))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([lifted]))   # the joint rests 3 up: skins +3 in z
    anim = UsdSkel.Animation.Define(stage, "/Face/Skel/Anim")
    anim.CreateBlendShapesAttr(["smile"])
    anim.CreateBlendShapeWeightsAttr().Set(Vt.FloatArray([0.0]), 0)
    anim.GetBlendShapeWeightsAttr().Set(Vt.FloatArray([1.0]), 2)
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    mesh = _mesh(stage, "/Face/Mouth", TRIANGLE)
    shape = UsdSkel.BlendShape.Define(stage, "/Face/Mouth/smile")
    shape.CreateOffsetsAttr(Vt.Vec3fArray([(0, 2, 0)]))
    shape.CreatePointIndicesAttr(Vt.IntArray([1]))                  # only vertex 1 moves
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    binding.CreateBlendShapesAttr(["smile"])
    binding.CreateBlendShapeTargetsRel().SetTargets([shape.GetPath()])
    binding.CreateJointIndicesPrimvar(True, 1).Set([0])
    binding.CreateJointWeightsPrimvar(True, 1).Set([1.0])
    stage.Save()

    seq = usd.load(path)
    base = np.array(TRIANGLE) + [0, 0, 3]
    for t, weight in enumerate((0.0, 0.5, 1.0)):              # weights interpolate linearly in time
        expected = base.copy()
        expected[1] += [0, 2 * weight, 0]
        np.testing.assert_allclose(seq.positions[t], expected, atol=1e-6)


def test_layers_outside_the_assets_folder_are_refused_before_usd_reads_them(tmp_path):
    """A sublayer or reference that resolves outside the file's folder (``..``, an
    absolute path, a symlink) is refused before the stage is composed; inside the
    folder, or with ``resource_root`` trusting a wider tree, it is read."""
    outside = tmp_path / "secret.usda"
    stage = _stage(outside)
    _mesh(stage, "/Tri", TRIANGLE)
    stage.Save()
    asset = tmp_path / "asset"
    asset.mkdir()
    for name, reference in (("dotdot.usda", "../secret.usda"), ("absolute.usda", str(outside))):
        stage = _stage(asset / name)
        stage.GetRootLayer().subLayerPaths.append(reference)
        stage.Save()
        with pytest.raises(InputFormatError, match="lies outside"):
            usd.load(asset / name)
    (asset / "link.usda").symlink_to(outside)
    stage = _stage(asset / "linked.usda")
    prim = stage.DefinePrim("/Ref")
    prim.GetReferences().AddReference("./link.usda", "/Tri")
    stage.Save()
    with pytest.raises(InputFormatError, match="lies outside"):
        usd.load(asset / "linked.usda")

    trusted = usd.load(asset / "dotdot.usda", resource_root=tmp_path)
    np.testing.assert_array_equal(trusted.positions[0], TRIANGLE)
    inside = asset / "part.usda"
    stage = _stage(inside)
    _mesh(stage, "/Tri", TRIANGLE)
    stage.Save()
    stage = _stage(asset / "whole.usda")
    stage.GetRootLayer().subLayerPaths.append("part.usda")
    stage.Save()
    assert usd.load(asset / "whole.usda").n_vertices == 3


def test_limits_are_checked_before_allocating(tmp_path):
    import dataclasses

    from meshseq_format.errors import LimitExceededError
    from meshseq_format.limits import DEFAULT_LIMITS

    path = tmp_path / "long.usda"
    stage = _stage(path, 0, 1e9)
    _mesh(stage, "/Tri", TRIANGLE)
    stage.Save()
    with pytest.raises(LimitExceededError, match="frames, more than the limit"):
        usd.load(path)
    small = dataclasses.replace(DEFAULT_LIMITS, max_sequence_bytes=100)
    stage = _stage(tmp_path / "ok.usda", 0, 10)
    _mesh(stage, "/Tri", TRIANGLE)
    stage.Save()
    with pytest.raises(LimitExceededError, match="Limits.max_sequence_bytes"):
        usd.load(tmp_path / "ok.usda", limits=small)
    with pytest.raises(LimitExceededError, match="of input"):
        usd.load(tmp_path / "ok.usda", limits=dataclasses.replace(DEFAULT_LIMITS, max_input_bytes=10))


def test_a_zero_time_code_rate_is_refused_before_sampling(tmp_path):
    path = tmp_path / "rate.usda"
    stage = _stage(path, 0, 2, tcps=0.0)
    _mesh(stage, "/Tri", TRIANGLE)
    stage.Save()
    for fps in (None, 24):
        with pytest.raises(InputFormatError, match="timeCodesPerSecond must be positive"):
            usd.load(path, fps=fps)
