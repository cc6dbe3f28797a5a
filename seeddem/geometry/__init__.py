"""Seed meshes, sphere packings, clump templates and the fluted-wheel device geometry."""
