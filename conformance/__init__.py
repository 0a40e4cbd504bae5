"""Conformance suite for the meshseq 1.0 stream format.

``conformance.reference`` is a decoder written from the text of
``spec/meshseq.md`` alone; it shares no code with ``meshseq_format``.
"""
