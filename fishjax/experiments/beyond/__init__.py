"""Experiments beyond the dissertation (ids X.n): capabilities its section 8.5 proposes."""
