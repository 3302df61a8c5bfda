"""Simulated hardware: the virtual Mona board (simavr) and, later, the CCPU bench."""
