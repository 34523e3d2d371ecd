"""Evaluation with the paper's protocol: success definitions, metrics with confidence intervals."""
