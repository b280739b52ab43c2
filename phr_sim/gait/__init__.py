"""The tripod gait: where the four actions sit in a step and the whole valve program of a walk."""
