"""From candidates to mechanisms: the mechanical constraints (section 5.3.3, Appendix A) and the
structure search h3 with its orderings and ground rules (section 5.3)."""
