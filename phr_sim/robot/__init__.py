"""The analytic robot (paper Secs. 3-4, 6): names and gait actions, parallel-pendulum kinematics,
Lagrange dynamics, masses, statics and strokes. numpy, SciPy and CasADi only: no MuJoCo, no files.
"""
