"""Throwaway stage kinds for tests/sim/test_throwaway_kind.py (issue 24, item 1).

They are registered only by that test (a fixture adds them to the tables of
:mod:`octoftc.sim.registry`), never by the package: the proof that a kind is one module and that
nothing generic names a kind.
"""
