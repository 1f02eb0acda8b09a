"""Without cyclonedds (a Pi without the dds extra): importing the DDS side is a one-line
`gnc.errors.DependencyError` saying how to get it, and ``gnc hardware run`` with DDS disabled
never imports cyclonedds. The package is blocked in a subprocess by a ``sys.meta_path``
finder that raises ImportError, as if it were not installed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

BLOCK = textwrap.dedent(
    """
    import sys

    class _NoCyclone:
        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] == "cyclonedds":
                raise ImportError(f"No module named {name!r} (blocked)", name=name)
            return None

    sys.meta_path.insert(0, _NoCyclone())
    """
)

IMPORT = BLOCK + textwrap.dedent(
    """
    import json
    from gnc.errors import DependencyError, GncError
    try:
        import cyclonedds  # the blocker works
        blocked = False
    except ImportError:
        blocked = True
    try:
        import gnc.hardware.dds
        print(json.dumps({"blocked": blocked, "error": None}))
    except DependencyError as exc:
        print(json.dumps({"blocked": blocked, "error": str(exc), "gnc": isinstance(exc, GncError),
                          "import_error": isinstance(exc, ImportError)}))
    """
)

# gnc hardware run (fake stack, UDP sink, stepped clock, 0.2 s), then: was cyclonedds imported?
RUN = BLOCK + textwrap.dedent(
    """
    import json, sys
    from gnc.cli import main
    argv = ["hardware", "run", "--vessel", "voyager", "--stack", "fake", "--clock", "stepped",
            "--duration", "0.2", "--log", sys.argv[1], "--set", 'actuators.sink="udp"',
            "--set", 'commands.bind="127.0.0.1:0"', "--set", 'pose.bind="127.0.0.1:0"',
            "--set", 'actuators.target="127.0.0.1:9"', *sys.argv[2:]]
    code = main(argv)
    print(json.dumps({"code": code, "cyclonedds": any(m.partition(".")[0] == "cyclonedds"
                                                      for m in sys.modules)}))
    """
)
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1")


def _run(script, *args):
    proc = subprocess.run(
        [sys.executable, "-c", script, *args],
        env=ENV, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr


def test_importing_the_dds_side_without_cyclonedds_says_how_to_get_it():
    got, _ = _run(IMPORT)
    assert got["blocked"], "the blocker did not block cyclonedds"
    msg = got["error"]
    assert msg is not None and got["gnc"] and got["import_error"]
    assert "\n" not in msg
    for hint in ("basin-gnc[dds]", "Raspberry Pi", "CYCLONEDDS_HOME", "--no-binary"):
        assert hint in msg, (hint, msg)


def test_hardware_run_without_dds_never_imports_cyclonedds(tmp_path):
    got, err = _run(RUN, str(tmp_path / "log"))
    assert got == {"code": 0, "cyclonedds": False}, err[-2000:]


def test_hardware_run_with_dds_enabled_is_a_one_line_error(tmp_path):
    got, err = _run(RUN, str(tmp_path / "log"), "--set", "dds.enabled=true")
    assert got["code"] == 2
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 1, err
    assert lines[0].startswith("gnc: error:") and "basin-gnc[dds]" in lines[0]
