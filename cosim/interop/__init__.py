"""Other masters than cosim's own, run on the same checked systems (cosim.system.System)."""
