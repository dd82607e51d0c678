"""Seed-paper reproductions and comparisons with real reference data (not imported by
the product).
"""
