"""The chapter-6 experiments (one module per id)."""
