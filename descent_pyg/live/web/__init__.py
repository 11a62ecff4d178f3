"""The live traffic display: a page served by the running ``descent live`` process (``--serve HOST:PORT``).

:mod:`.geometry` turns the airfield into drawable JSON, :mod:`.ticks` turns each tick into one self-contained
snapshot, :mod:`.hub` hands snapshots to clients through bounded queues, :mod:`.server` is the HTTP server
(page, airfield, server-sent events) and :mod:`.display` ties them into the observer the live loop calls.
"""
