"""Shared pytest set-up."""

import os

from hypothesis import settings

# Property tests are deterministic in CI so that a failure reproduces.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
