"""Development helpers shared by tests, examples and the benchmark (not
shipped in the extension)."""
