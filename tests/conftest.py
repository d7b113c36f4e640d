"""Suite-wide test settings.

Under CI (the CI environment variable set, as `.ci/run` runs) Hypothesis draws the same
examples on every run (derandomize): a CI result depends on the commit, not on the draw.
Locally it keeps searching afresh, which is how new failing cases are found.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
