"""Context sampling: current-segment association, Potential Reachable Sets, radius and top-K samplers.

Imports ``core`` (and, through the airfield objects it is given, ``maps``) only.
"""
