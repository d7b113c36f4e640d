"""Suite-wide test settings.

Under CI (the CI environment variable set, as `.ci/run` runs) Hypothesis draws the same
examples on every run (derandomize): a CI result depends on the commit, not on the draw.
Locally it keeps searching afresh, which is how new failing cases are found.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager

import pytest
from hypothesis import settings

from sitl.compiled import build_mode

settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture
def refused() -> Callable[[str], AbstractContextManager[object]]:
    """``with refused("word"): call(...)``: the call is refused for an argument of the wrong
    type or shape (a float for an int, a 2-tuple for a 3-vector).

    The interpreted sources check such arguments themselves and raise ValueError naming the
    argument (``word`` must be in the message); the compiled build checks the annotations at
    the call and raises TypeError naming the expected type. Either way nothing is changed.
    """

    @contextmanager
    def check(word: str) -> Iterator[object]:
        with pytest.raises((ValueError, TypeError)) as info:
            yield info
        if info.type is ValueError:
            assert re.search(word, str(info.value)), str(info.value)
        else:
            assert build_mode() == "compiled", f"TypeError from the pure sources: {info.value}"

    return check
