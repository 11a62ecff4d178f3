"""What the fuzzer feeds: the kinds of input file it mutates and the airport its seed files come from.

Held apart from the seed writers and the mutators, which both need these names, so that neither imports the
other's module for them.
"""

from __future__ import annotations

SEED_AIRPORT = "KMSY"
KINDS = ("csv", "osm", "pkl", "limits", "yaml", "checkpoint", "feed_csv", "feed_adsb")
