"""Physical plausibility as differentiable terms and the joint refinement
that minimises them (docs/spec.md §13)."""
