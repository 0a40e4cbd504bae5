"""USD (``.usd``, ``.usda``, ``.usdc``, ``.usdz``) import and export through Pixar's own
library (``pxr``, from the ``usd-core`` wheel: the optional extra ``meshseq[usd]``).
Nothing here parses USD itself.

Import: every ``UsdGeomMesh`` under the stage's default prim (or ``prim=PATH``), in
depth-first order, one sub-mesh per mesh prim, vertex order kept; polygons are
fan-triangulated as the OBJ reader does (``a b c d`` gives ``(a,b,c), (a,c,d)``), and a
``leftHanded`` mesh's triangles are reversed so that every triangle is counter-clockwise.
What is read is what ``usdview`` shows by default: active, defined prims; instances
expanded (instance proxies); purposes ``default`` and ``proxy`` (``render`` and
``guide`` prims are skipped, as usdview hides them); prims invisible at the first frame
skipped; the prototypes below a ``UsdGeomPointInstancer`` are not expanded (skipped with
a warning).  Positions are in world space: each frame's ``points`` (time samples,
interpolated by USD) under the prim's animated transforms (``UsdGeomXformCache``).  A
mesh bound to a ``UsdSkel`` skeleton is deformed by USD's own skinning
(``UsdSkelSkinningQuery.ComputeSkinnedPoints``, after its blend shapes), then placed by
the skeleton's world transform.

Frames: without ``fps``, at every time code from the stage's ``startTimeCode`` to its
``endTimeCode`` in steps of one (the frames usdview plays; ``fps`` becomes
``timeCodesPerSecond``); with ``fps``, at ``start + i / fps`` seconds over the same range,
``floor(duration * fps + 1e-9) + 1`` frames, as for glTF.  A stage with no time range
authored takes the range of the time samples of what it reads, and a stage with none at
all is one frame.  Frame times start at ``startTimeCode / timeCodesPerSecond``; when that
is not zero the sequence keeps explicit ``times``.

Export: a ``/<name>`` Xform (the default prim) holding one ``UsdGeomMesh`` per sub-mesh
(or one for the whole sequence), polygonal (``subdivisionScheme = "none"``), static
topology, time-sampled ``points`` and ``extent``; ``timeCodesPerSecond`` and
``framesPerSecond`` are the sequence's fps, frame ``i`` is at time code
``times[i] * fps`` (``i`` for a sequence without explicit times), and the stage states
``upAxis = "Y"`` and ``metersPerUnit = 1`` (a MeshSequence carries no units; glTF's
convention).  ``.usdz`` packages a ``.usdc`` layer.  Files are written atomically.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from collections.abc import Iterator
from typing import BinaryIO
from pathlib import Path

import numpy as np

from meshseq_format.errors import InputFormatError, InvalidOptionsError, LimitExceededError, UnavailableError
from meshseq_format.limits import DEFAULT_LIMITS, Limits
from meshseq_format.model import MeshSequence, Progress, SubMesh

from .registry import FormatSpec, register

SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
ALEMBIC_SUFFIX = ".abc"
_VISIBLE_PURPOSES = ("default", "proxy")
_SIGNATURES = (b"#usda", b"PXR-USDC")  # the text and the binary (crate) layer


def _require_pxr() -> None:
    """Import ``pxr`` or raise an ``UnavailableError`` saying how to install it; the
    public functions call this first, the helpers then import from ``pxr`` freely."""
    try:
        import pxr  # noqa: F401
    except ImportError:
        raise UnavailableError("USD files need Pixar's usd-core: pip install 'meshseq[usd]'") from None


# ------------------------------------------------------------------------------ import


def load(path: str | os.PathLike, *, fps: float | None = None, prim: str | None = None,
         progress: Progress | None = None, limits: Limits | None = None,
         resource_root: str | os.PathLike | None = None) -> MeshSequence:
    """Read the meshes of a USD stage (see the module docstring for what is read and
    how frames are sampled).

    fps: sampling rate in frames per second; None samples every time code.
    prim: path of the prim whose meshes are read (default: the default prim, else the
        whole stage).
    progress: ``progress(done, total)`` after each frame.
    limits: the resource policy (``meshseq_format.limits``): the layers' bytes and the
        sequence's frames x vertices are checked before USD opens or we allocate.
    resource_root: the folder the layers may come from (default: the file's own); every
        sublayer, reference and payload is resolved first and must be a regular file
        inside it, so that an untrusted file cannot make USD read the rest of the machine.
    """
    _require_pxr()
    from pxr import Tf, Usd, UsdGeom

    source = os.fspath(path)
    if fps is not None and not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise InvalidOptionsError(f"fps must be a positive number, got {fps!r}")
    if not os.path.isfile(source):
        raise InputFormatError(f"{source}: no such file")
    if source.lower().endswith(ALEMBIC_SUFFIX) and not Usd.Stage.IsSupportedFile(source):
        raise UnavailableError(f"{source}: this usd-core build has no Alembic plugin (usdAbc); "
                               f"convert the file to .usd with a USD build that has one")
    limits = limits or DEFAULT_LIMITS
    _confine_layers(source, os.fspath(resource_root) if resource_root is not None else None, limits)
    try:
        stage = Usd.Stage.Open(source, Usd.Stage.LoadAll)
    except Tf.ErrorException as err:
        raise InputFormatError(f"{source}: cannot open as USD ({_first_line(err)})") from None
    if stage is None:
        raise InputFormatError(f"{source}: cannot open as USD")
    tcps = stage.GetTimeCodesPerSecond()
    if not (math.isfinite(tcps) and tcps > 0):
        raise InputFormatError(f"{source}: timeCodesPerSecond must be positive, got {tcps}")
    root = _root(stage, prim, source)
    meshes = _meshes(root, source)
    skinning = _skinning(stage, meshes)
    codes = _time_codes(stage, meshes, skinning, tcps, fps, source, limits.max_frames)
    first = Usd.TimeCode(codes[0])
    meshes = [mesh for mesh in meshes if mesh.ComputeVisibility(first) != UsdGeom.Tokens.invisible]
    if not meshes:
        raise InputFormatError(f"{source}: no visible mesh under {root.GetPath()}")

    topology = [_triangles(mesh, codes[0], source) for mesh in meshes]
    counts = [n for n, _ in topology]
    limits.check_sequence(len(codes), sum(counts), source, faces=sum(len(tri) for _, tri in topology))
    positions = np.empty((len(codes), sum(counts), 3), dtype=np.float32)
    for t, code in enumerate(codes):
        time = Usd.TimeCode(code)
        xforms = UsdGeom.XformCache(time)
        start = 0
        for mesh, n in zip(meshes, counts):
            positions[t, start:start + n] = _world_points(mesh, n, time, xforms, skinning, source)
            start += n
        if progress is not None:
            progress(t + 1, len(codes))

    faces, submeshes, v_start, f_start = [], [], 0, 0
    for mesh, (n, tri) in zip(meshes, topology):
        faces.append(tri + v_start)
        submeshes.append(SubMesh(mesh.GetPrim().GetName(), v_start, n, f_start, len(tri),
                                 str(mesh.GetPrim().GetPath())))
        v_start += n
        f_start += len(tri)
    seconds = np.asarray(codes, dtype=np.float64) / tcps
    rate = float(fps) if fps is not None else float(tcps)
    return MeshSequence(positions, np.concatenate(faces), fps=rate,
                        times=None if seconds[0] == 0 else seconds,
                        name=Path(source).stem, submeshes=tuple(submeshes))


def _confine_layers(source: str, resource_root: str | None, limits: Limits) -> None:
    """Walk the layer stack before USD composes it: every sublayer, reference and
    payload, resolved against the layer that names it, must be a regular file inside
    ``resource_root`` (default: the folder of ``source``); their sizes together are
    bounded by ``limits.max_input_bytes``.  A ``.usdz`` package counts as one file."""
    from pxr import Sdf, Tf

    root = os.path.realpath(resource_root if resource_root is not None else os.path.dirname(os.path.abspath(source)))
    pending, seen, total = [os.path.abspath(source)], set(), 0
    while pending:
        named = pending.pop()
        path = os.path.realpath(named)
        if path in seen:
            continue
        seen.add(path)
        if os.path.commonpath([root, path]) != root:
            raise InputFormatError(f"{source}: the layer {named} lies outside {root}; refused "
                                   f"(resource_root= trusts a wider tree)")
        if not os.path.isfile(path):
            raise InputFormatError(f"{source}: the layer {named} is not a regular file")
        total += os.path.getsize(path)
        limits.check_input(total, source)
        if path.lower().endswith(".usdz"):
            continue
        try:
            layer = Sdf.Layer.FindOrOpen(path)
        except Tf.ErrorException as err:
            raise InputFormatError(f"{source}: cannot open {_layer_name(named, source)} as USD "
                                   f"({_first_line(err)})") from None
        if layer is None:
            raise InputFormatError(f"{source}: cannot open {_layer_name(named, source)} as USD")
        pending.extend(layer.ComputeAbsolutePath(dependency)
                       for dependency in layer.GetCompositionAssetDependencies() if dependency)


def _layer_name(named: str, source: str) -> str:
    return "it" if os.path.abspath(named) == os.path.abspath(source) else f"the layer {named}"


def _first_line(err: Exception) -> str:
    """USD's message without its C++ location: the part after `` : '`` of the first line."""
    line = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return line.split(" : '", 1)[-1].rstrip("'")


def _root(stage, prim: str | None, source: str):
    """The prim whose meshes are read."""
    if prim is None:
        default = stage.GetDefaultPrim()
        return default if default else stage.GetPseudoRoot()
    from pxr import Sdf

    if not Sdf.Path.IsValidPathString(prim) or not Sdf.Path(prim).IsAbsolutePath():
        raise InvalidOptionsError(f"{source}: --prim must be an absolute prim path like /Root/Mesh, got {prim!r}")
    found = stage.GetPrimAtPath(prim)
    if not found:
        raise InputFormatError(f"{source}: no prim at {prim}")
    return found


def _meshes(root, source: str) -> list:
    """The ``UsdGeomMesh`` prims usdview shows by default, depth-first."""
    from pxr import Usd, UsdGeom

    found = []
    walk = iter(Usd.PrimRange(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
    for prim in walk:
        if prim.IsA(UsdGeom.PointInstancer):
            warnings.warn(f"{source}: {prim.GetPath()} is a PointInstancer; its prototypes are not "
                          f"expanded", stacklevel=3)
            walk.PruneChildren()
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable and imageable.ComputePurpose() not in _VISIBLE_PURPOSES:
            walk.PruneChildren()
            continue
        if prim.IsA(UsdGeom.Mesh):
            found.append(UsdGeom.Mesh(prim))
    return found


def _skinning(stage, meshes: list) -> dict:
    """For each skinned mesh's path: its skinning query, skeleton query and blend-shape
    query (None without blend shapes)."""
    from pxr import Usd, UsdSkel

    wanted = {mesh.GetPath() for mesh in meshes}
    cache, found = UsdSkel.Cache(), {}
    for prim in Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if not prim.IsA(UsdSkel.Root):
            continue
        root = UsdSkel.Root(prim)
        cache.Populate(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
        for binding in cache.ComputeSkelBindings(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
            skeleton = cache.GetSkelQuery(binding.GetSkeleton())
            for query in binding.GetSkinningTargets():
                path = query.GetPrim().GetPath()
                if path in wanted and path not in found:
                    shapes = (UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(query.GetPrim()))
                              if query.HasBlendShapes() else None)
                    found[path] = (query, skeleton, shapes)
    return found


def _time_codes(stage, meshes: list, skinning: dict, tcps: float, fps: float | None, source: str,
                max_frames: int) -> list[float]:
    """The time codes of the frames."""
    if stage.HasAuthoredTimeCodeRange():
        start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    else:
        samples = sorted(set(_sample_times(meshes, skinning)))
        if not samples:
            return [0.0]
        start, end = samples[0], samples[-1]
    if not (math.isfinite(start) and math.isfinite(end)) or end < start:
        raise InputFormatError(f"{source}: the stage's time range [{start}, {end}] is empty")
    if fps is None:
        count = math.floor(end - start + 1e-9) + 1
        step = 1.0
    else:
        count = math.floor((end - start) / tcps * fps + 1e-9) + 1
        step = tcps / fps
    if count > max_frames:
        raise LimitExceededError(f"{source}: sampling [{start}, {end}] gives {count:,} frames, more than "
                                 f"the limit of {max_frames:,}")
    return [start + i * step for i in range(count)]


def _sample_times(meshes: list, skinning: dict) -> Iterator[float]:
    """Every time sample of what the frames are evaluated from: points, the transforms
    of the meshes and their ancestors, and skeleton animations."""
    from pxr import UsdGeom

    for mesh in meshes:
        yield from mesh.GetPointsAttr().GetTimeSamples()
        prim = mesh.GetPrim()
        while prim:
            xformable = UsdGeom.Xformable(prim)
            if xformable:
                for op in xformable.GetOrderedXformOps():
                    yield from op.GetAttr().GetTimeSamples()
            prim = prim.GetParent()
    for query, skeleton, _ in skinning.values():
        yield from query.GetTimeSamples()
        animation = skeleton.GetAnimQuery()
        if animation:
            yield from animation.GetJointTransformTimeSamples()
            yield from animation.GetBlendShapeWeightTimeSamples()


def _triangles(mesh, code: float, source: str) -> tuple[int, np.ndarray]:
    """The vertex count and the (F, 3) counter-clockwise triangles of a mesh."""
    from pxr import Usd, UsdGeom

    label = f"{source}: {mesh.GetPath()}"
    for attr in (mesh.GetFaceVertexCountsAttr(), mesh.GetFaceVertexIndicesAttr()):
        if attr.GetNumTimeSamples() > 1:
            raise InputFormatError(f"{label}: {attr.GetName()} is time-sampled (the topology changes)")
    time = Usd.TimeCode(code)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    points = mesh.GetPointsAttr().Get(time)
    n_vertices = len(points) if points is not None else 0
    if n_vertices == 0:
        raise InputFormatError(f"{label}: the mesh has no points")
    if counts.size and counts.min() < 3:
        raise InputFormatError(f"{label}: a face has {counts.min()} vertices (at least 3 needed)")
    if counts.sum() != len(indices):
        raise InputFormatError(f"{label}: faceVertexCounts sum to {counts.sum()} but "
                               f"faceVertexIndices has {len(indices)} entries")
    if indices.size and (indices.min() < 0 or indices.max() >= n_vertices):
        raise InputFormatError(f"{label}: faceVertexIndices must lie in [0, {n_vertices - 1}]")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    fan = np.repeat(starts, counts - 2)
    offset = np.arange(len(fan)) - np.repeat(np.cumsum(counts - 2) - (counts - 2), counts - 2)
    triangles = np.stack([indices[fan], indices[fan + offset + 1], indices[fan + offset + 2]], axis=1)
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        triangles = triangles[:, ::-1]
    return n_vertices, np.ascontiguousarray(triangles)


def _world_points(mesh, n_vertices: int, time, xforms, skinning: dict, source: str) -> np.ndarray:
    """One frame's world-space points of a mesh."""
    from pxr import Vt

    points = mesh.GetPointsAttr().Get(time)
    if points is None or len(points) != n_vertices:
        raise InputFormatError(f"{source}: {mesh.GetPath()} has {0 if points is None else len(points)} "
                               f"points at time code {time.GetValue()}, {n_vertices} at the first frame")
    skinned = skinning.get(mesh.GetPath())
    if skinned is None:
        matrix = xforms.GetLocalToWorldTransform(mesh.GetPrim())
    else:
        query, skeleton, shapes = skinned
        points = Vt.Vec3fArray(points)
        if shapes is not None:
            _apply_blend_shapes(points, query, skeleton, shapes, time)
        transforms = skeleton.ComputeSkinningTransforms(time)
        if not query.ComputeSkinnedPoints(transforms, points, time):
            raise InputFormatError(f"{source}: {mesh.GetPath()}: USD could not skin the mesh at time code "
                                   f"{time.GetValue()}")
        matrix = xforms.GetLocalToWorldTransform(skeleton.GetPrim())
    local = np.asarray(points, dtype=np.float64)
    m = np.asarray(matrix, dtype=np.float64)  # row-vector convention: p' = p M
    return (local @ m[:3, :3] + m[3, :3]).astype(np.float32)


def _apply_blend_shapes(points, query, skeleton, shapes, time) -> None:
    """Deform ``points`` in place by the skeleton animation's blend-shape weights."""
    animation = skeleton.GetAnimQuery()
    if not animation:
        return
    weights = animation.ComputeBlendShapeWeights(time)
    mapper = query.GetBlendShapeMapper()
    if mapper is not None:
        weights = mapper.Remap(weights)
    sub_weights, shape_indices, sub_indices = shapes.ComputeSubShapeWeights(weights)
    shapes.ComputeDeformedPoints(sub_weights, shape_indices, sub_indices,
                                 shapes.ComputeBlendShapePointIndices(), shapes.ComputeSubShapePointOffsets(),
                                 points)


# ------------------------------------------------------------------------------ export


def save(seq: MeshSequence, path: str | os.PathLike, *, progress: Progress | None = None) -> None:
    """Write ``seq`` as a USD stage (layout in the module docstring); the suffix picks
    the encoding: ``.usda`` text, ``.usdc``/``.usd`` binary crate, ``.usdz`` package."""
    _require_pxr()
    from pxr import Sdf, Usd, UsdUtils

    target = os.fspath(path)
    suffix = Path(target).suffix.lower()
    if suffix not in SUFFIXES:
        raise InvalidOptionsError(f"{target}: a USD file ends in {', '.join(SUFFIXES)}")
    directory = os.path.dirname(os.path.abspath(target))
    layer_suffix = ".usdc" if suffix == ".usdz" else suffix
    with tempfile.TemporaryDirectory(prefix=".meshseq-usd-", dir=directory) as staging:
        layer_path = os.path.join(staging, Path(target).stem + layer_suffix)
        stage = Usd.Stage.CreateNew(layer_path)
        _author(stage, seq, progress)
        stage.GetRootLayer().Save()
        written = layer_path
        if suffix == ".usdz":
            written = os.path.join(staging, Path(target).name)
            if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(layer_path), written):
                raise InvalidOptionsError(f"{target}: USD could not write the .usdz package")
        os.replace(written, target)


def _author(stage, seq: MeshSequence, progress: Progress | None) -> None:
    """Author ``seq`` on an empty stage."""
    from pxr import Tf, Usd, UsdGeom, Vt

    fps = seq.fps
    codes = seq.times * fps if seq.times is not None else np.arange(seq.n_frames, dtype=np.float64)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(float(codes[0]))
    stage.SetEndTimeCode(float(codes[-1]))
    root = UsdGeom.Xform.Define(stage, "/" + Tf.MakeValidIdentifier(seq.name or "sequence"))
    stage.SetDefaultPrim(root.GetPrim())

    parts = _parts(seq)
    used: set[str] = set()
    meshes = []
    for name, vertices, faces in parts:
        prim_name = _unique(Tf.MakeValidIdentifier(name or "mesh"), used)
        mesh = UsdGeom.Mesh.Define(stage, root.GetPath().AppendChild(prim_name))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.reshape(-1).astype(np.int32)))
        meshes.append((mesh.CreatePointsAttr(), mesh.CreateExtentAttr(), vertices))
    for t in range(seq.n_frames):
        code = Usd.TimeCode(float(codes[t]))
        for points_attr, extent_attr, vertices in meshes:
            frame = seq.positions[t, vertices]
            points_attr.Set(Vt.Vec3fArray.FromNumpy(frame), code)
            extent_attr.Set(Vt.Vec3fArray.FromNumpy(np.stack([frame.min(axis=0), frame.max(axis=0)])), code)
        if progress is not None:
            progress(t + 1, seq.n_frames)


def _parts(seq: MeshSequence) -> list[tuple[str, slice, np.ndarray]]:
    """(name, vertex range, local faces) of each mesh prim: one per sub-mesh when the
    sub-meshes tile the sequence and each one's faces stay inside its own vertices,
    else one for everything."""
    subs = seq.submeshes
    tiled = (subs and sum(s.vertex_count for s in subs) == seq.n_vertices
             and sum(s.face_count for s in subs) == seq.n_faces)
    if tiled:
        parts = []
        for sub in subs:
            faces = seq.faces[sub.face_start:sub.face_start + sub.face_count] - sub.vertex_start
            if faces.size and (faces.min() < 0 or faces.max() >= sub.vertex_count):
                break
            parts.append((sub.name, slice(sub.vertex_start, sub.vertex_start + sub.vertex_count), faces))
        else:
            return parts
    return [(seq.name, slice(0, seq.n_vertices), seq.faces)]


def _unique(name: str, used: set[str]) -> str:
    candidate, k = name, 1
    while candidate in used:
        candidate, k = f"{name}_{k}", k + 1
    used.add(candidate)
    return candidate


def _sniff(file: BinaryIO) -> bool:
    return file.read(8).startswith(_SIGNATURES)


FORMAT = register(FormatSpec("usd", SUFFIXES, load=load, save=save, sniff=_sniff,
                             load_options=("prim", "limits", "resource_root")))
