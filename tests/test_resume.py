"""A served session survives kill -9: the app autosaves, a restart with the file resumes it and
replans exactly what the killed server showed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import textwrap

import numpy as np
import pytest
from _proc import Lines, popen

from hyperguider.app import OperatorApp, free_port
from hyperguider.session import read_session_file

SERVER = textwrap.dedent(
    """
    import json, sys, time
    from pathlib import Path
    from hyperguider.app import OperatorApp, free_port

    out = Path(sys.argv[1])
    app = OperatorApp("stairs10", port=free_port(), export_dir=out.parent, autosave=out)
    s = app.session
    s.wait()
    s.add_obstacle((0.5, -0.4, 0.3), (0.3, 0.3, 0.3))
    s.set_goal((3.6, 0.05, 1.274), 0.3)
    result = s.learn(10)
    s.wait()
    app._autosaver.flush()
    snap = s.snapshot()
    print(json.dumps({
        "converged": result.converged,
        "cells": snap.result.global_plan.cells.tolist(),
        "states": len(snap.result.states),
        "version": snap.state.version,
    }), flush=True)
    while True:
        time.sleep(1)
    """
)


@pytest.mark.slow
def test_kill_9_then_resume_replans_the_same_path(tmp_path):
    path = tmp_path / "work.hgsession"
    proc = popen(["-c", SERVER, str(path)], stderr=subprocess.DEVNULL)
    try:
        line = Lines(proc.stdout).until(lambda x: x.startswith("{"), 240)
        shown = json.loads(line)
        assert shown["converged"]
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    saved = read_session_file(path)
    assert len(saved.state.obstacles) == 1
    assert np.allclose(saved.state.goal.position, (3.6, 0.05, 1.274))

    app = OperatorApp(port=free_port(), export_dir=tmp_path, session_file=path)
    try:
        s = app.session
        assert s.state.obstacles == saved.state.obstacles
        assert s.state.goal == saved.state.goal and s.state.start == saved.state.start
        assert s.position_weights == saved.position_weights
        assert s.action_weights == saved.action_weights
        result = s.learn(1)
        plan = result.final.global_plan
        assert plan.cells.tolist() == shown["cells"]
        assert len(result.final.states) == shown["states"]
    finally:
        app.close()
