"""Other masters than cosim's own, run on the same checked systems (cosim.engine.system.System)."""
