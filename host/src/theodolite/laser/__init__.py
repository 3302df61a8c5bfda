"""Rotating-laser positioning: CCPU frames, angles, triangulation and the tools built on them."""
