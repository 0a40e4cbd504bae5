"""The encoder of whole streams (informative): a ``MeshSequence`` in, a stream out.

Everything here is the encoder's choice within what the spec allows: the grid (from
frame 0's box and the bits, or from a tolerance), the weight table (``weight_search``),
the segment layout (key-frame interval), each inter frame's error-prediction mode and
base (by coded cost, the paper's correlation thresholds, or fixed) and, with a
tolerance, each residual.  The encoder runs the decoder's reconstruction kernels in
closed loop (``intra_encode``, ``inter_encode``): every prediction is made from decoded
values, and each residual is the one of least magnitude that keeps the coordinate
within the tolerance (lossless: the one that reproduces the nearest grid value).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from . import container, syntax
from .bytesio import write_atomically
from .connectivity import canonical_faces
from .connectivity_encoder import encode_connectivity
from .errors import EncodingError, InvalidOptionsError
from .inter import MODE_NAMES, MODE_NONE, MODE_SPATIAL, MODE_TEMPORAL, WeightTable, first_stage, inter_encode
from .intra import intra_encode
from .model import MeshSequence, Progress, SubMesh
from .options import DEFAULT_BITS, EncodeOptions
from .quantize import Grid
from .rangecoder import BitEncoder
from .rotation import ADAPTIVE as ADAPTIVE_ROTATION, LINEAR, ROTATION, RingRotations
from .residuals import ADAPTIVE, INTER, INTRA, SECTION_8, ResidualModel, encode_residuals, residuals_cost
from .shape_encoder import choose_shapes
from .shapes import Shapes, write_shapes
from .temporal import (EXTRAPOLATION, LOWRANK, MAX_REFERENCES, MIN_REFERENCES, PREVIOUS, REFERENCE, FrameMode,
                       base_frame, write_tool)
from .topology import Topology, build_topology, parallelogram_budget, parallelogram_work
from .weight_search import choose_weights

FIXED_MODES = {name: number for number, name in enumerate(MODE_NAMES)}


def _canonical_face_ranges(seq: MeshSequence) -> tuple[SubMesh, ...] | None:
    """Sub-meshes re-pointed at the canonical face order, or None if a range would break."""
    if not seq.submeshes:
        return ()
    position = canonical_faces(seq.faces)[1]
    result = []
    for sub in seq.submeshes:
        pos = np.sort(position[sub.face_start:sub.face_start + sub.face_count])
        if len(pos) and pos[-1] - pos[0] + 1 != len(pos):
            return None
        start = int(pos[0]) if len(pos) else 0
        result.append(SubMesh(sub.name, sub.vertex_start, sub.vertex_count, start, sub.face_count,
                              sub.mesh_name, sub.primitive))
    return tuple(result)


def _segment_starts(n_frames: int, interval: int) -> list[int]:
    return list(range(0, n_frames, interval)) if interval > 0 else [0]


def threshold_mode(errors: np.ndarray, previous_errors: np.ndarray, t1: float, t2: float) -> int:
    """The paper's rule: correlation of this and last frame's error vectors picks the mode."""
    a = errors.astype(np.float64).ravel()
    b = previous_errors.astype(np.float64).ravel()
    denom = np.sqrt((a * a).sum() * (b * b).sum())
    corr = float((a * b).sum() / denom) if denom > 0 else 0.0
    if corr > t2:
        return MODE_TEMPORAL
    if corr < t1:
        return MODE_SPATIAL
    return MODE_NONE


def _error_modes(options: EncodeOptions, motion: np.ndarray, topo: Topology, w_flat: np.ndarray,
                 previous: np.ndarray, first_inter: bool) -> list[int]:
    """The error-prediction modes the encoder may pick for one frame and base (``motion``:
    the frame's nearest grid values minus the base)."""
    if options.error_prediction in FIXED_MODES:
        return [FIXED_MODES[options.error_prediction]]
    if first_inter:
        return [MODE_NONE]
    if options.error_prediction == "thresholds":
        return [threshold_mode(motion - first_stage(motion, topo, w_flat), previous, *options.thresholds)]
    return [MODE_NONE, MODE_TEMPORAL, MODE_SPATIAL]


class _Targets:
    """What the encoder codes, in rank order: ``q`` (T, V, 3), every frame's nearest grid
    coordinates (for the weights and the cheap rankings), and ``bounds(t)``, the (lo, hi)
    frame t's reconstruction may take per component: q itself when lossless, the
    coordinates within ``max_error`` of the input otherwise."""

    def __init__(self, seq: MeshSequence, grid: Grid, order: np.ndarray, max_error: float | None) -> None:
        self.q = np.empty(seq.positions.shape, dtype=np.int64)
        for t, frame in enumerate(seq.positions):
            self.q[t] = grid.quantize(frame[order], t)
        self._seq, self._grid, self._order, self._max_error = seq, grid, order, max_error

    def bounds(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        if self._max_error is None:
            return self.q[t], self.q[t]
        return self._grid.tolerance_bounds(self._seq.positions[t][self._order], self._max_error, t)


#: Reference frames closest to a frame (L1 distance) whose cost is compared exactly.
REFERENCE_SHORTLIST = 3
#: The L1 distances that shortlist reference frames look at every this many vertices.
L1_SAMPLE_STRIDE = 8
#: A 1.1 base is tried only when its L1 distance to the frame is below this many times
#: the previous frame's.
L1_BAR = 1
#: Inter frames at a segment's start on which the encoding policies are compared...
POLICY_TRIAL_FRAMES = 8
#: ...unless the segment has at most this many vertex-frames: then all of them.
WHOLE_TRIAL_VERTEX_FRAMES = 1 << 19
#: A segment of at most this many vertex-frames also tries the policies with section 8's
#: coding throughout (their frame modes priced by it), with ``residual_coding="auto"``.
PLAIN_TRIAL_VERTEX_FRAMES = 1 << 16
#: Candidates with a 1.1 base priced exactly per frame, after a cheap first ranking.
PRICED_TOOL_CANDIDATES = 2
#: After this many inter frames without a rotation first stage, it is tried only on
#: every this-many-th frame of the segment until one takes it.
ROTATION_PROBE_INTERVAL = 8
#: The share of a frame's bits a rotation first stage must save over the best linear
#: one to be chosen (bench/README.md: "Rotation and decoding time").
ROTATION_MIN_GAIN = 0.05


def _candidate_bases(q_rank: np.ndarray, start: int, t: int, options: EncodeOptions,
                     low_rank: np.ndarray | None) -> list[FrameMode]:
    """Bases worth pricing for frame t: the previous frame, the extrapolation, the
    earlier frames of the segment (up to ``options.references`` back) closest to frame t
    and the frame's low-rank base (``low_rank``: every frame's, or None)."""
    i = t - start
    bases = [FrameMode(MODE_NONE)]
    if low_rank is not None:   # priced whatever its distance: its residuals are mostly rounding
        bases.append(FrameMode(MODE_NONE, LOWRANK))
    frame = q_rank[t, ::L1_SAMPLE_STRIDE]
    # A 1.1 base farther from the frame than the previous frame rarely pays: skipped.
    bar = L1_BAR * int(np.abs(frame - q_rank[t - 1, ::L1_SAMPLE_STRIDE]).sum())
    if options.extrapolation and i >= 2:
        extrapolated = 2 * q_rank[t - 1, ::L1_SAMPLE_STRIDE] - q_rank[t - 2, ::L1_SAMPLE_STRIDE]
        if np.abs(frame - extrapolated).sum() < bar:
            bases.append(FrameMode(MODE_NONE, EXTRAPOLATION, 2))
    depth = min(options.references, i)
    if depth >= 2:
        distances = np.arange(2, depth + 1)
        window = q_rank[t - depth:t + 1, ::L1_SAMPLE_STRIDE]
        l1 = np.abs(window[-1][None] - window[-1 - distances]).sum(axis=(1, 2))
        for k in np.argsort(l1, kind="stable")[:REFERENCE_SHORTLIST]:
            if l1[k] < bar:
                bases.append(FrameMode(MODE_NONE, REFERENCE, int(distances[k])))
    return bases


def _rough_bits(residuals: np.ndarray) -> int:
    """A cheap ranking of residual candidates: the coder's decision count (zero flags and
    twice each magnitude's bit length)."""
    return residuals.size + 2 * int(np.frexp(residuals.astype(np.float64))[1].sum())


def _choose_frame_mode(options: EncodeOptions, targets: _Targets, start: int, t: int, history: list[np.ndarray],
                       low_rank: np.ndarray | None, topo: Topology, w_flat: np.ndarray, model: ResidualModel,
                       prev_errors: np.ndarray, prev_r: np.ndarray, rotations: RingRotations | None) -> FrameMode:
    """The (base, error mode, first stage) of frame t whose residuals the coder prices
    cheapest, among the few that a cheap first ranking keeps; ``history`` holds the
    decoded frames, ``low_rank`` every frame's low-rank base (or None), ``rotations``
    the ring rotations of the decoded frames (None: no rotation first stage)."""
    candidates = []
    lo, hi = targets.bounds(t)
    for base in _candidate_bases(targets.q, start, t, options, low_rank):
        base_q = base_frame(base, history, None if low_rank is None else low_rank[t])
        stages = [LINEAR] + ([ROTATION, ADAPTIVE_ROTATION] if rotations is not None and base.base == PREVIOUS else [])
        for mode in _error_modes(options, targets.q[t] - base_q, topo, w_flat, prev_errors, t == start + 1):
            for stage in stages:
                plain = base.base == PREVIOUS and stage == LINEAR
                if mode == MODE_SPATIAL and not plain and options.error_prediction == "cost":
                    continue  # to save time, the cost choice tries spatial prediction on the 1.0 prediction only
                residuals = inter_encode(lo, hi, mode, base_q, prev_errors, topo, w_flat, rotations, stage)[0]
                candidates.append((FrameMode(mode, base.base, base.distance, stage), residuals))
    if len(candidates) == 1:
        return candidates[0][0]
    # The previous frame's linear candidates (1.0's choice) are always priced, so a frame
    # never costs more than 1.0's greedy choice; of the others at most the best two by a
    # cheap ranking.
    plain = [c for c in candidates if not _uses_tools(c[0])]
    bar = min((_rough_bits(r) for _m, r in plain), default=None)
    ranked = sorted((_rough_bits(r), k) for k, (m, r) in enumerate(candidates) if _uses_tools(m))
    # A tool is priced only when the cheap ranking puts it ahead of the plain candidates.
    candidates = plain + [candidates[k] for rough, k in ranked[:PRICED_TOOL_CANDIDATES]
                          if bar is None or rough < bar]
    if len(candidates) == 1:
        return candidates[0][0]
    costs = [residuals_cost(model, INTER, r, topo.nbr_indptr, topo.nbr_indices, prev_r) for _m, r in candidates]
    # A rotation first stage takes about 2.5x a linear frame's decoding time (its ring
    # frames), so it must save ROTATION_MIN_GAIN of the best linear candidate's bits.
    linear = min((c for c, (m, _r) in zip(costs, candidates) if m.first_stage == LINEAR), default=math.inf)
    costs = [c if m.first_stage == LINEAR or c <= (1 - ROTATION_MIN_GAIN) * linear else math.inf
             for c, (m, _r) in zip(costs, candidates)]
    return candidates[int(np.argmin(costs))][0]


def _policies(options: EncodeOptions) -> list[EncodeOptions]:
    """The encoding policies a segment's trial compares.  A frame's cheapest choice can
    make later frames dearer (its residuals are their context, its error vectors their
    temporal prediction), so the greedy choice may lose to plainer ones over a segment:
    with the 1.1 tools on, the same greedy choice without error prediction, without the
    tools, and without both, are tried too.  With the tools off the 1.0 encoder's one
    policy remains (its streams stay as they were)."""
    if options.references == 1 and not options.extrapolation and not options.rotation:
        return [options]
    plain = replace(options, references=1, extrapolation=False, rotation=False)
    policies = [options, plain]
    if options.rotation:
        policies.append(replace(options, rotation=False))  # the 1.1 tools without the 1.2 one
    if options.error_prediction == "cost":
        policies += [replace(options, error_prediction="none"), replace(plain, error_prediction="none")]
    return policies


#: Bytes a TOOL chunk adds to a stream: its table entry and its one-byte payload.
TOOL_CHUNK_BYTES = container.ENTRY_SIZE + 1
#: Bytes an (empty) ROTN chunk adds: its table entry.
ROTN_CHUNK_BYTES = container.ENTRY_SIZE


def _uses_tools(mode: FrameMode) -> bool:
    """Whether a frame needs the TOOL chunk's syntax (a 1.1 base or a 1.2 first stage)."""
    return mode.base != PREVIOUS or mode.first_stage != LINEAR


@dataclass(frozen=True)
class SegmentCoding:
    """A segment's frame modes and range-coded data: ``coded`` with section 16's coding
    if ``adaptive``, else section 8's, and, where the encoder compares the two
    (``residual_coding="auto"``), ``plain``: section 8's coding of the same residuals."""

    modes: list[FrameMode]
    coded: bytes
    adaptive: bool
    plain: bytes | None = None

    def prefer_plain(self) -> bool:
        """Whether section 8's coding of it is smaller than section 16's with RESC's bytes."""
        return self.plain is not None and len(self.plain) <= len(self.coded) + RESC_CHUNK_BYTES

    def as_plain(self) -> SegmentCoding:
        return SegmentCoding(self.modes, self.plain, False)


#: Bytes a RESC chunk adds to a stream: its table entry (its payload is empty).
RESC_CHUNK_BYTES = container.ENTRY_SIZE


def _trial_bytes(segment: SegmentCoding) -> int:
    """What a segment's coding adds to the stream: the range-coded bytes (the smaller
    coding's, with the RESC chunk for section 16's), the distance bytes of its reference
    frames and, if it uses a 1.1 tool, the TOOL chunk (and ROTN for a 1.2 first stage)."""
    coded = len(segment.coded) + (RESC_CHUNK_BYTES if segment.adaptive else 0)
    if segment.plain is not None:
        coded = min(coded, len(segment.plain))
    distances = sum(m.base == REFERENCE for m in segment.modes)
    tool = TOOL_CHUNK_BYTES if any(_uses_tools(m) for m in segment.modes) else 0
    rotn = ROTN_CHUNK_BYTES if any(m.first_stage != LINEAR for m in segment.modes) else 0
    return coded + distances + tool + rotn


def _encode_segment(targets: _Targets, start: int, stop: int, low_rank: np.ndarray | None, topo: Topology,
                    w_flat: np.ndarray, options: EncodeOptions, progress: Callable[[], None],
                    forced: Sequence[FrameMode] | None) -> SegmentCoding:
    """Code one segment with the policy (``_policies``) that codes its first
    ``POLICY_TRIAL_FRAMES`` inter frames (all of a small segment) in the fewest bytes,
    or with the ``forced`` frame modes; ``low_rank``: every frame's low-rank base, or None.
    With ``residual_coding="auto"`` the trial of that policy also decides the residual
    coding of the rest of the segment."""
    if forced is not None:
        return _encode_greedy(targets, start, stop, low_rank, topo, w_flat, options, progress, forced)
    policies = _policies(options)
    if len(policies) > 1:
        trial_frames = POLICY_TRIAL_FRAMES if targets.q.shape[1] * (stop - start) > WHOLE_TRIAL_VERTEX_FRAMES \
            else stop
        trial_stop = min(stop, start + 1 + trial_frames)
        if options.residual_coding == "auto" and targets.q.shape[1] * (stop - start) <= PLAIN_TRIAL_VERTEX_FRAMES:
            policies += [replace(policy, residual_coding="plain") for policy in policies]
        trials = [_encode_greedy(targets, start, trial_stop, low_rank, topo, w_flat, policy, lambda: None)
                  for policy in policies]
        best = min(range(len(policies)), key=lambda k: _trial_bytes(trials[k]))
        if trial_stop == stop:
            for _ in range(start, stop):
                progress()
            return trials[best]
        options = policies[best]
        if options.residual_coding == "auto":
            options = replace(options, residual_coding="plain" if trials[best].prefer_plain() else "adaptive")
    return _encode_greedy(targets, start, stop, low_rank, topo, w_flat, options, progress)


def _encode_greedy(targets: _Targets, start: int, stop: int, low_rank: np.ndarray | None, topo: Topology,
                   w_flat: np.ndarray, options: EncodeOptions, progress: Callable[[], None],
                   forced: Sequence[FrameMode] | None = None) -> SegmentCoding:
    """Code one segment greedily, each inter frame with the mode ``_choose_frame_mode``
    picks (or the ``forced`` one), priced with the coding the options ask for (section
    16's for "auto", which also codes the residuals with section 8's)."""
    capacity = 8 * 3 * targets.q.shape[1]
    adaptive = options.residual_coding != "plain"
    coders = [(BitEncoder(capacity), ResidualModel(ADAPTIVE if adaptive else SECTION_8))]
    if options.residual_coding == "auto":
        coders.append((BitEncoder(capacity), ResidualModel(SECTION_8)))
    model = coders[0][1]
    zeros = np.zeros_like(targets.q[0])
    residuals, q = intra_encode(*targets.bounds(start), topo)
    for enc, m in coders:
        encode_residuals(enc, m, INTRA, residuals, topo.nbr_indptr, topo.nbr_indices, zeros)
    progress()
    modes = []
    history = [q]  # the decoded frames of the segment, newest first, as many as a base may need
    prev_errors, prev_r = zeros, zeros
    depth = max(options.references, 2, *(m.depth for m in forced or ()))
    unturned = 0  # inter frames since the last one that took a rotation first stage
    for t in range(start + 1, stop):
        if forced is None:
            # Where no frame has turned for a while, the ring rotations (about half a
            # rotation frame's encoding time) are worked out only every few frames.
            turns = options.rotation and (unturned < ROTATION_PROBE_INTERVAL
                                          or (t - start) % ROTATION_PROBE_INTERVAL == 0)
        else:
            turns = forced[t - start - 1].first_stage != LINEAR
        rotations = RingRotations(history[1], history[0], topo) if turns and t - start >= 2 else None
        mode = (forced[t - start - 1] if forced is not None else
                _choose_frame_mode(options, targets, start, t, history, low_rank, topo, w_flat, model, prev_errors,
                                   prev_r, rotations))
        base_q = base_frame(mode, history, None if low_rank is None else low_rank[t])
        residuals, q, errors = inter_encode(*targets.bounds(t), mode.error_mode, base_q, prev_errors, topo, w_flat,
                                            rotations, mode.first_stage)
        for enc, m in coders:
            encode_residuals(enc, m, INTER, residuals, topo.nbr_indptr, topo.nbr_indices, prev_r)
        modes.append(mode)
        unturned = 0 if mode.first_stage != LINEAR else unturned + 1
        history = [q, *history[:depth - 1]]
        prev_errors, prev_r = errors, residuals
        progress()
    coded = [enc.finish() for enc, _m in coders]
    return SegmentCoding(modes, coded[0], adaptive, coded[1] if len(coded) > 1 else None)


def _on_grid(grid: Grid, seq: MeshSequence, order: np.ndarray, topo: Topology,
             options: EncodeOptions) -> tuple[Grid, _Targets, WeightTable]:
    """The grid, the targets on it and the weights chosen for them."""
    if not grid.within_float32():
        raise EncodingError("frame 0's coordinates are too close to the float32 limit for a grid that "
                            "decoders accept (spec section 3.1); scale the sequence down"
                            + ("" if options.max_error is None else " or use a smaller --max-error"))
    # The one whole-sequence array the encoder holds: grid coordinates in rank order.
    targets = _Targets(seq, grid, order, options.max_error)
    return grid, targets, choose_weights(targets.q, topo, options.weights)


#: The step ratios a tolerance's grid trial compares (``Grid.for_tolerance``): a wider
#: tolerance interval (in steps) gives the dead zone more room but makes every nonzero
#: residual larger; the best ratio rises as the tolerance grows against the motion
#: (bench/tolerance.py).  1.05 is about the plain grid of step 2 E (at exactly 1,
#: rounding leaves some coordinate of a long sequence no grid value within E).
TOLERANCE_STEP_RATIOS = (1.05, 1.25, 1.5, 2.0, 3.0)
#: A long sequence's step ratios are compared on this many windows spread evenly over
#: it, each coded as a segment of POLICY_TRIAL_FRAMES inter frames (the first frames
#: alone mislead: at the 12-bit grid's worst error, samba's picked 1.5, which codes the
#: whole 4 % larger than the plain grid).
TOLERANCE_TRIAL_WINDOWS = 4


def _tolerance_windows(n_vertices: int, n_frames: int, first_stop: int) -> list[tuple[int, int]]:
    """(start, stop) of the frames the step ratio trial codes: the first segment if small
    (as the policy trial), else TOLERANCE_TRIAL_WINDOWS evenly spread windows."""
    if n_vertices * first_stop <= WHOLE_TRIAL_VERTEX_FRAMES:
        return [(0, first_stop)]
    length = min(n_frames, 1 + POLICY_TRIAL_FRAMES)
    starts = np.unique(np.linspace(0, n_frames - length, TOLERANCE_TRIAL_WINDOWS).round().astype(int))
    return [(int(start), int(start) + length) for start in starts]


def _tolerance_grid(seq: MeshSequence, order: np.ndarray, topo: Topology, options: EncodeOptions,
                    first_stop: int) -> tuple[Grid, _Targets, WeightTable]:
    """The grid of the step ratio that codes the trial windows (``_tolerance_windows``)
    in the fewest bytes, with the targets and weights on it."""
    windows = _tolerance_windows(seq.n_vertices, seq.n_frames, first_stop)
    best, best_bytes, failure = None, None, None
    for ratio in TOLERANCE_STEP_RATIOS:
        try:
            chosen = _on_grid(Grid.for_tolerance(seq.positions[0], options.max_error, ratio), seq, order, topo,
                              options)
            w_flat = chosen[2].per_neighbour(topo)
            size = sum(_trial_bytes(_encode_greedy(chosen[1], start, stop, None, topo, w_flat, options,
                                                   lambda: None))
                       for start, stop in windows)
        except EncodingError as exc:  # e.g. no float32 within E on this grid: the next ratios may have one
            failure = failure or exc
            continue
        if best is None or size < best_bytes:
            best, best_bytes = chosen, size
    if best is None:
        raise failure
    return best


def _check_frame_modes(frame_modes: Sequence[FrameMode], starts: list[int], n_frames: int) -> None:
    """InvalidOptionsError unless ``frame_modes`` gives every inter frame a mode that a
    decoder accepts at its place (spec sections 10 and 14.2)."""
    n_inter = n_frames - len(starts)
    if len(frame_modes) != n_inter:
        raise InvalidOptionsError(f"frame_modes has {len(frame_modes)} modes for the {n_inter} inter frames")
    modes = iter(frame_modes)
    for start, stop in zip(starts, [*starts[1:], n_frames], strict=True):
        for t in range(start + 1, stop):
            i, mode = t - start, next(modes)   # the frame is inter frame i of its segment
            if not isinstance(mode, FrameMode) or mode.error_mode not in (MODE_NONE, MODE_TEMPORAL, MODE_SPATIAL):
                raise InvalidOptionsError(f"frame {t}: {mode!r} is not a FrameMode with error mode 0, 1 or 2")
            fits = {PREVIOUS: mode.distance == 1, EXTRAPOLATION: i >= 2, LOWRANK: mode.distance == 1,
                    REFERENCE: 2 <= mode.distance <= min(i, MAX_REFERENCES)}.get(mode.base, False)
            fits = fits and (mode.first_stage == LINEAR or mode.first_stage in (ROTATION, ADAPTIVE_ROTATION)
                             and mode.base == PREVIOUS and i >= 2)
            if not fits:
                raise InvalidOptionsError(f"frame {t} (inter frame {i} of its segment) cannot take {mode!r}")


def encode(seq: MeshSequence, options: EncodeOptions | None = None, progress: Progress | None = None, *,
           frame_modes: Sequence[FrameMode] | None = None) -> bytes:
    """Compress a mesh sequence into a meshseq stream (version 1.0, or 1.1 / 1.2 when it
    uses a tool of that version).

    ``frame_modes`` replaces the encoder's per-frame choice (section 10 leaves it to the
    encoder): one ``temporal.FrameMode`` (error mode, base, distance) per inter frame in
    frame order, each one a decoder accepts at its place in its segment
    (InvalidOptionsError otherwise).  It is for conformance streams and experiments; the
    command line does not offer it.
    """
    options = (options or EncodeOptions()).effective()
    if not isinstance(seq, MeshSequence):
        raise TypeError("encode() takes a MeshSequence")
    starts = _segment_starts(seq.n_frames, options.keyframe_interval)
    if frame_modes is not None:
        _check_frame_modes(frame_modes, starts, seq.n_frames)
    conn_payload, connectivity = encode_connectivity(seq.faces, seq.n_vertices, options.keep_face_order)
    submeshes = seq.submeshes
    if not options.keep_face_order and seq.submeshes:
        remapped = _canonical_face_ranges(seq)
        if remapped is None:
            conn_payload, connectivity = encode_connectivity(seq.faces, seq.n_vertices, True)
        else:
            submeshes = remapped
    if parallelogram_work(connectivity.faces) > parallelogram_budget(seq.n_vertices, seq.n_faces):
        raise EncodingError("too many faces share edges: decoders refuse the stream (spec section 12)")
    topo = build_topology(connectivity.faces, connectivity.order)
    if options.max_error is None:
        grid, targets, table = _on_grid(Grid.for_frame(seq.positions[0], options.bits or DEFAULT_BITS), seq,
                                        connectivity.order, topo, options)
    else:
        grid, targets, table = _tolerance_grid(seq, connectivity.order, topo, options,
                                               starts[1] if len(starts) > 1 else seq.n_frames)
    w_flat = table.per_neighbour(topo)
    header = syntax.Header(seq.n_vertices, seq.n_faces, seq.n_frames, grid, seq.fps, seq.times,
                           options.keyframe_interval)
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], seq.n_frames)

    shapes = choose_shapes(targets.q, topo) if options.low_rank else None
    forced_low_rank = frame_modes is not None and any(m.base == LOWRANK for m in frame_modes)
    if forced_low_rank and shapes is None:
        raise InvalidOptionsError("frame_modes uses low-rank bases, but the encoder found no shapes for them")

    def stream(with_shapes: bool, tick: Callable[[], None]) -> bytes:
        low_rank = np.stack([shapes.base(t) for t in range(seq.n_frames)]) if with_shapes else None
        segments = []
        coding = options
        for i, start in enumerate(starts):
            stop = starts[i + 1] if i + 1 < len(starts) else seq.n_frames
            forced = None if frame_modes is None else frame_modes[start - i:stop - i - 1]
            segment = _encode_segment(targets, start, stop, low_rank, topo, w_flat, coding, tick, forced)
            if coding.residual_coding == "auto":
                # The first segment decides the stream's residual coding (RESC, version
                # 1.2, only when it is smaller); the others are coded with it alone.
                segment = segment.as_plain() if segment.prefer_plain() else segment
                coding = replace(coding, residual_coding="adaptive" if segment.adaptive else "plain")
            segments.append((start, stop, segment))
        return _assemble(header, conn_payload, table, starts, segments, shapes, topo, seq, submeshes)

    if shapes is None:
        return stream(False, tick)
    # The low-rank base only where it pays for its SHAP chunk: the stream without it
    # is coded too, and the smaller one kept.
    with_shapes = stream(True, tick)
    if forced_low_rank:
        return with_shapes
    without = stream(False, lambda: None)
    return with_shapes if len(with_shapes) < len(without) else without


def _assemble(header: syntax.Header, conn_payload: bytes, table: WeightTable, starts: list[int],
              segments: list[tuple[int, int, SegmentCoding]], shapes: Shapes | None, topo: Topology,
              seq: MeshSequence, submeshes: tuple[SubMesh, ...]) -> bytes:
    """The stream of the coded segments: TOOL (and minor version 1) only when a frame
    needs a section 14 base or a section 15 first stage, SHAP (and minor version 2) only
    when a frame takes the low-rank base, ROTN (minor version 2) only when a frame turns,
    RESC (and minor version 2) when the segments use section 16's residual coding;
    otherwise a 1.0 stream."""
    used = [m for *_range, segment in segments for m in segment.modes if _uses_tools(m)]
    adaptive = segments[0][2].adaptive
    depth = max((m.depth for m in used), default=0)
    low_rank = any(m.base == LOWRANK for m in used)
    turns = any(m.first_stage != LINEAR for m in used)
    chunks = [(b"HEAD", container.FLAG_REQUIRED, syntax.write_head(header)),
              (b"CONN", container.FLAG_REQUIRED, conn_payload),
              (b"PRED", container.FLAG_REQUIRED, syntax.write_pred(table)),
              (b"FIDX", container.FLAG_REQUIRED, syntax.write_fidx(starts))]
    if depth:
        chunks.append((b"TOOL", container.FLAG_REQUIRED, write_tool(max(depth, MIN_REFERENCES))))
    if turns:
        chunks.append((b"ROTN", container.FLAG_REQUIRED, b""))
    if adaptive:
        chunks.append((b"RESC", container.FLAG_REQUIRED, b""))
    if low_rank:
        chunks.append((b"SHAP", container.FLAG_REQUIRED, write_shapes(shapes, topo)))
    if seq.name or submeshes:
        chunks.append((b"META", 0, syntax.write_meta(seq, submeshes)))
    for start, stop, segment in segments:
        chunks.append((b"SEGM", container.FLAG_REQUIRED,
                       syntax.write_segment(start, stop, segment.modes, segment.coded, depth > 0)))
    return container.pack(chunks, (1, 2) if low_rank or turns or adaptive else (1, 1) if depth else (1, 0))

def write(path: str | os.PathLike, seq: MeshSequence, options: EncodeOptions | None = None,
          progress: Progress | None = None) -> int:
    """Encode ``seq`` into ``path`` atomically (no partial file on failure); returns its size."""
    data = encode(seq, options, progress)
    write_atomically(path, data)
    return len(data)
