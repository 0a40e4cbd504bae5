"""Test assets made from the Khronos samples: a textured, skinned asset with several
animations (none of the shared samples has more than one animation that deforms)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from .test_bad_files import pack_glb, split_glb

# name -> factor on the key times of CesiumMan's one animation
CESIUM_CLIPS = {"Walk": 1.0, "Quick": 0.5, "Quicker": 0.25}


def cesium_man_clips(source: Path, target: Path) -> Path:
    """CesiumMan (textured, skinned) with three animations: its own as "Walk", and
    "Quick" and "Quicker", the same keys at half and a quarter of the times."""
    document, binary = split_glb(source.read_bytes())
    binary = bytearray(binary)
    (walk,) = document["animations"]
    animations = []
    for name, factor in CESIUM_CLIPS.items():
        clip = copy.deepcopy(walk)
        clip["name"] = name
        scaled = {}
        for sampler in clip["samplers"]:
            if sampler["input"] not in scaled:
                scaled[sampler["input"]] = _scaled_times(document, binary, sampler["input"], factor)
            sampler["input"] = scaled[sampler["input"]]
        animations.append(clip)
    document["animations"] = animations
    document["buffers"][0]["byteLength"] = len(binary)
    target.write_bytes(pack_glb(document, bytes(binary)))
    return target


def _scaled_times(document: dict, binary: bytearray, index: int, factor: float) -> int:
    """A new float accessor: accessor ``index``'s key times times ``factor``."""
    accessor = document["accessors"][index]
    view = document["bufferViews"][accessor["bufferView"]]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    keys = np.frombuffer(binary, "<f4", accessor["count"], start) * np.float32(factor)
    binary += b"\0" * (-len(binary) % 4)
    document["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": keys.nbytes})
    binary += keys.astype("<f4").tobytes()
    document["accessors"].append({"bufferView": len(document["bufferViews"]) - 1, "componentType": 5126,
                                  "count": len(keys), "type": "SCALAR",
                                  "min": [float(keys.min())], "max": [float(keys.max())]})
    return len(document["accessors"]) - 1
