"""Hydra plugins of the cg project (Hydra looks for plugins in the hydra_plugins namespace package only)."""
