"""Datasets: `Sample`s with ground truth, dataset adapters, splits."""
from shapes.sample import Sample

__all__ = ["Sample"]
