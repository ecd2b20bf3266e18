"""Dataset tools: toy data, feature cache, GR00T interchange, checks."""
