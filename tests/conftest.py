"""Settings for the whole suite. The property-based tests explore new random examples when run
by hand and replay one fixed set in CI (`--hypothesis-profile=ci`, passed by
tests/stages/90-pytest.sh), so that a CI verdict depends on the code alone; what a local run
finds becomes an @example in its test."""

from hypothesis import settings

settings.register_profile("ci", derandomize=True)
