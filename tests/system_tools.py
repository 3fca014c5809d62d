"""Marks for tests that need a system tool: skipped without it on a developer's machine; under CI
(CI=true, where .ci/run installs it) the tool's absence fails the test instead."""

import os
import shutil

import pytest

needs_chromium = pytest.mark.skipif(shutil.which("chromium") is None and os.environ.get("CI") != "true",
                                    reason="Debian's chromium is not installed (apt-get install chromium)")
