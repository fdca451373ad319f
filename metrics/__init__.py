"""Shared extraction, matching and detection metrics: pure, keyword-only, no state, no disk."""
from metrics.detection import DetectionScores, detection_scores
from metrics.extraction import extract_points
from metrics.matching import match_points

__all__ = ["DetectionScores", "detection_scores", "extract_points", "match_points"]
