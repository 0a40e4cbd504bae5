"""Benchmarks: the rate-distortion study (``rd``), its report (``report``) and the
baseline codecs it compares against (``baselines``)."""
