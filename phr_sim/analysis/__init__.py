"""Analysis: verdicts against the paper and the acceptance limits, gas and range, the reproduction."""
