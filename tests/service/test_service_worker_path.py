"""The solver processes run the installed ``service.worker``, whatever the working directory.

A server started from a directory that holds a ``service/`` package of its own (a
user's project, a checkout of another version) must not preload and fork that
package's worker: Python 3.11's forkserver puts the working directory first on its
path unless ``PYTHONSAFEPATH`` is set (service.pool._ensure_forkserver).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

PROGRAM = textwrap.dedent("""
    import json
    from service.pool import Pool
    if __name__ == "__main__":
        pool = Pool("small", 1, 1)
        backends = pool.start()
        print(json.dumps([b["name"] for b in backends]))
        pool.stop()
""")


def test_workers_ignore_a_service_package_in_the_working_directory(tmp_path):
    here = tmp_path / "project"
    here.mkdir()
    fake = here / "service"
    fake.mkdir()
    (fake / "__init__.py").write_text("")
    marker = tmp_path / "imported-the-wrong-worker"
    (fake / "worker.py").write_text(f"open({str(marker)!r}, 'w').close()\n"
                                    "raise SystemExit('the working directory worker ran')\n")
    # a script elsewhere, as the console script is: its own directory is first on its
    # path, so it imports the installed service; its working directory is the project
    script = tmp_path / "serve.py"
    script.write_text(PROGRAM)
    proc = subprocess.run([sys.executable, str(script)], cwd=here,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not marker.exists()
    assert "closed-form" in proc.stdout  # the installed worker described its backends
