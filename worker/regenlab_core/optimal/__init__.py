"""Optimal regeneration: the dissertation's Appendix I (the generic servo problem, `servo`)."""
