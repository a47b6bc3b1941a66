"""The chapter-5 experiments (one module per id)."""
