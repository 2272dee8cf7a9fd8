"""The evaluation protocol of the TP-ProMP paper (protocol.py), its baselines (baselines/) and figures (plot.py)."""
