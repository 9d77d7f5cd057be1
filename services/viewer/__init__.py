"""Viewer service: the operator's live (and replayed) view of everything on the bus, in Rerun."""
