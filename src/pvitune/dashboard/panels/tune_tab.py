"""The Tune tab's sections, top to bottom: what a clinician reaches for first comes first (viser orders a
container's children by `order`; these are below every default order, so the sections keep this order whichever
panel builds first). The suggestions come first so that a suggestion, its predictions and its Accept / Edit / Reject
are in view without scrolling on a 1180x820 screen (under the pinned header there is room for them, not for the
knobs above them too); the knobs follow, then the one Push they share with the curve points."""

SUGGESTIONS = -60.0
KNOBS = -50.0
PUSH = -40.0
CURVE_POINTS = -20.0
EARLIER_VERSIONS = -10.0
