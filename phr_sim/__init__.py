"""phr-sim: a digital twin of a pneumatic hexapod robot (analytic model, optimiser, MuJoCo twin)."""

__version__ = "0.1.0"
