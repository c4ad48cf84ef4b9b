"""tests/ros2 needs rosbags (the ``ros2`` extra); without it every test here skips."""

import pytest

pytest.importorskip("rosbags")
