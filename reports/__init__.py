"""Tables and figures rendered from stored run results (never re-runs a method)."""
