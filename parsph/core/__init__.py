"""Numerics: kernels, pair search and the C0 model's pair sums. No communication here."""
