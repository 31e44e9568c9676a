"""Gait generation as multiple-shooting CasADi NLPs solved with Ipopt (layer B beyond the paper)."""
