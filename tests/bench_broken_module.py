"""A module that fails while importing (for the agent loader's error test)."""

import this_dependency_does_not_exist  # noqa: F401
