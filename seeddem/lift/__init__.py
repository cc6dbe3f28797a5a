"""The cylinder-lift studies: fills, comparisons, trends, tier offsets, fidelity cost."""
