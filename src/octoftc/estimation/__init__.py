"""Fault detection and isolation: the stages selected by ``fdi.kind`` that write the fault report."""
