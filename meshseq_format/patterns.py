"""The numbers the neighbourhood patterns and the first-stage weights are made of, shared
by the topology (spec section 6), the inter-frame rule (section 10) and the PRED chunk
(section 3.3); here, without numpy, so that reading a stream's header chunks needs none.

A vertex's pattern is its neighbour count K (at most ``MAX_NEIGHBOURS``) and a mask of
which of its K (K - 1) / 2 neighbour pairs share an edge; its key is
``K << MASK_BITS | mask``.  Weights are fixed point with ``WEIGHT_BITS`` fraction bits
(``WEIGHT_ONE`` is 1.0), at most ``WEIGHT_LIMIT`` in magnitude.
"""

MAX_NEIGHBOURS = 8
MASK_BITS = MAX_NEIGHBOURS * (MAX_NEIGHBOURS - 1) // 2
WEIGHT_BITS = 12
WEIGHT_ONE = 1 << WEIGHT_BITS
WEIGHT_LIMIT = (1 << 15) - 1
