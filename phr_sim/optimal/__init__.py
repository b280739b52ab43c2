"""Optimal control (Sec. 5, 7): a generic Gauss pseudospectral solver and the PHR's stage problems."""
