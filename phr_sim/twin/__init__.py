"""The MuJoCo twin: the only package that imports MuJoCo. Model builder, twin, chamber bank,
the one stepping loop with its hooks, and the stage and gait experiments built on it.
"""
