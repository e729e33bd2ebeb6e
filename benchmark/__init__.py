"""The ``benchmark`` CLI and experiment orchestration (configs and presets, run, eval, plots)."""
