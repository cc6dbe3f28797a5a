"""The two papers' own tables, and their studies analysed from those tables."""
