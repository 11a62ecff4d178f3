"""Names of the scene heterograph's node types, edge types and attributes (named once).

Scene ``HeteroData`` schema (one scene = one focal agent at the last history step ``t = H-1``):

``data['agent']`` (``A`` agents present at ``t``):
    - ``hist``       float ``[A, H, D_hist]``  history in the agent's own last-pose frame:
      (x, y, z, speed_mps, cos dyaw, sin dyaw[, interp_flag]); x/y metres, z normalised altitude
    - ``hist_mask``  bool  ``[A, H]``  True where the history step has a value (``[ORG]`` or interpolated;
      the interpolation flag itself is an optional feature of ``hist``)
    - ``pos``        float ``[A, 2]``  last pose position, internal metric frame (m, x north, y east)
    - ``yaw``        float ``[A]``     last pose yaw (rad, = compass heading)
    - ``z``          float ``[A]``     normalised altitude at ``t``
    - ``cls``        long  ``[A]``     0 aircraft, 1 ground vehicle (Amelia Type 2 "unknown" -> 1)
    - ``focal``      bool  ``[A]``     exactly one True per scene
    - ``cur_seg``    long  ``[A]``     index (into this scene's ``segment`` nodes) of the current segment, -1 if none;
      per scene (batching does not offset it): in a batch use ``model.tokens.current_segment_index``
``data['segment']`` (``S`` sampled segments):
    - ``points``     float ``[S, P, 2]`` points in the segment's own frame (m)
    - ``pos``        float ``[S, 2]``    centre position (m)
    - ``yaw``        float ``[S]``       centre heading (rad)
    - ``seg_type``   long  ``[S]``       0 taxiway, 1 runway, 2 hold line
    - ``length``     float ``[S]``       metres
    - ``global_id``  long  ``[S]``       index into the airfield's full segment table
    - ``token``      float ``[S, D]``    optional: the segment encoder's tokens, precomputed for a static map
      (:class:`~descent_pyg.live.predict.StaticMapModel`); the network then skips its segment encoder
``data['route']`` (``C`` candidate routes of the focal agent, only with ``routes.num_routes > 0``; see
:mod:`descent_pyg.sampling.routes`):
    - ``pts``        float ``[C, M, 2]`` route points every ``routes.spacing_m`` of arc length, focal frame (m);
      route 0 is the heading line
    - ``kind``       long  ``[C, M]``    segment type under each point (0 taxiway, 1 runway, 2 hold line, 3 off graph)
Edges (``edge_index`` [2, E], ``edge_attr`` [E, 4] = relative pose of src seen from dst,
see :func:`descent_pyg.core.geometry.relative_pose_t`):
    - ``(segment, succ, segment)``   b follows a (a -> b)
    - ``(segment, to, agent)``       sampled context segment -> agent (every sampled segment -> the focal agent;
      the ``segment_neighbors`` nearest sampled segments -> each other agent)
    - ``(agent, to, agent)``         agent -> agent within the interaction radius (no self loops)
Targets on ``data['agent']`` (only meaningful where ``focal``):
    - ``fut``        float ``[A, F, 3]`` future (x, y, z) in the agent's own frame (m, m, normalised)
    - ``fut_mask``   bool  ``[A, F]``    True at ``[ORG]`` ground-truth steps
Graph-level metadata: ``airport``, ``file`` (strings, collated to lists) and ``frame`` (Frame value at the
last history step), ``agent_id`` (ints, collated to ``[B]`` tensors).
"""

AGENT = "agent"
SEGMENT = "segment"
ROUTE = "route"

SUCC = (SEGMENT, "succ", SEGMENT)
SEG_TO_AGENT = (SEGMENT, "to", AGENT)
AGENT_TO_AGENT = (AGENT, "to", AGENT)
EDGE_TYPES = (SUCC, SEG_TO_AGENT, AGENT_TO_AGENT)
# Built by the scene encoder (with model.agent_to_segment), not stored in the data: each segment -> agent edge
# reversed, so a segment hears the traffic on and near it (LaneGCN's actor-to-lane relation).
AGENT_TO_SEG = (AGENT, "to", SEGMENT)

SEGMENT_TYPES = ("taxiway", "runway", "hold_line")
TAXIWAY, RUNWAY, HOLD_LINE = 0, 1, 2
# Kinds of the points of a candidate route (sampling/routes.py): the segment types, and past the graph
OFF_GRAPH = 3
ROUTE_POINT_KINDS = 4

AGENT_CLASSES = ("aircraft", "ground_vehicle")
AIRCRAFT, GROUND_VEHICLE = 0, 1
# Amelia Type codes: 0 aircraft, 1 vehicle, 2 unknown. Unknown tracks are treated as ground vehicles
# (they are slow, surface-bound and mostly airside service traffic in the real data).
AMELIA_TYPE_TO_CLASS = {0: AIRCRAFT, 1: GROUND_VEHICLE, 2: GROUND_VEHICLE}
# Criticality weights by Amelia Type (docs/format.md §5).
AMELIA_TYPE_WEIGHT = {0: 1.0, 1: 0.1, 2: 0.2}

# The lateral hit (metrics/manoeuvre.py, docs/format.md §6): a mode ends within max(25 m, 30 % of |y|) of
# the ground truth's lateral offset y (focal frame); the goal selection's miss penalty uses the same tolerance.
LATERAL_HIT_MIN_M = 25.0
LATERAL_HIT_FRACTION = 0.3

HIST_LEN = 10
FUT_LEN = 50
SEQ_LEN = HIST_LEN + FUT_LEN
EVAL_HORIZONS = (20, 50)

# Amelia scene feature order (SEQ_IDX, docs/format.md §3): agent_sequences[..., i].
SEQ_FIELDS = ("Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "x", "y", "z")
SEQ_SPEED, SEQ_HEADING, SEQ_LAT, SEQ_LON, SEQ_RANGE, SEQ_BEARING, SEQ_X, SEQ_Y, SEQ_Z = range(9)
KNOTS_TO_MPS = 0.51444445
