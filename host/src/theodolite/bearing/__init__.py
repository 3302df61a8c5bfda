"""Mona IR bearing system: the board client, and (with later issues) calibration and tools."""
