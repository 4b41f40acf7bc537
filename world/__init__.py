"""The worlds every body explores: maze files, generated mazes, metric geometry, ray casting."""
