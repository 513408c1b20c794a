"""Section 6 of the paper: matching and metrics, the evaluation protocol, and the reports."""
