"""Shared pytest configuration: hypothesis profiles picked by HYPOTHESIS_PROFILE (default "fast")."""

import os

from hypothesis import settings

settings.register_profile("fast", max_examples=30, deadline=None)
settings.register_profile("slow", max_examples=500, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fast"))
