"""Evaluation: classic explorers and VL-Explore missions on the same floor plan, and the
paper's metrics (success rate, mean inverse path length, SPL, EPS). docs/eval.md."""
