"""Baseline codecs for the rate-distortion study, each a real encoder and decoder.

- ``deltas``: frame 0 and temporal deltas of the quantised positions through xz or zstd.
- ``draco``: Draco (DracoPy) on every frame on its own.
- ``pca``: Alexa and Mueller 2000, principal components of the trajectory matrix.
- ``elp``: Dynapack's space-time extended Lorenzo predictor (Ibarria and Rossignac 2003).
- ``meshopt``: meshoptimizer's vertex codec (npm ``meshoptimizer``, through Node).
- ``gltfpack``: the glTF exporter's asset (one morph target per frame) through gltfpack.

All quantise on ``meshseq_format.quantize.Grid`` with the same bits as meshseq, so
errors are comparable.  ``common`` holds the header and connectivity helpers they share.
"""
