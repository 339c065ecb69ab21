import shutil

from procs import Procs
import pytest


@pytest.fixture
def procs():
    p = Procs()
    yield p
    p.stop_all()


@pytest.fixture(scope='session')
def ros2_cmd():
    exe = shutil.which('ros2')
    if exe is None:
        pytest.fail('ros2 is not on PATH: run the tests through scripts/test.sh '
                    '(which sources scripts/env.sh)')
    return exe
