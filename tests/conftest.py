"""Test-wide settings: hypothesis runs derandomised (repeatable in CI) and without deadlines
(the first call of a CasADi or MuJoCo function compiles, which is not what we test)."""

from hypothesis import settings

settings.register_profile("phr", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("phr")
