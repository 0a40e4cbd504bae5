"""Conformance suite for the meshseq 1.0 stream format.

``conformance.reference`` is a decoder written from the text of
``spec/meshseq-1.0.md`` alone; it shares no code with ``meshseq_format``.
"""
