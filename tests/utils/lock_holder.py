"""A process that races for a run folder's lock (launched by tests/utils/test_lock.py).

``python lock_holder.py FOLDER COMMAND``: loads neurofuzzy/utils/lock.py by path (standard library only, so it starts
in milliseconds), prints "ready", waits for one line on stdin (the start signal, sent to both racers at once), then
takes the lock. The winner prints "locked" and holds it until stdin closes (exit 0); the loser prints the one-line
error on stderr and exits 2, as the CLI does. With a third argument "kill-me" the winner holds it until killed.
"""

import importlib.util
import sys
from pathlib import Path

spec = importlib.util.spec_from_file_location(
    "nf_lock", Path(__file__).resolve().parents[2] / "neurofuzzy" / "utils" / "lock.py")
lock = importlib.util.module_from_spec(spec)
spec.loader.exec_module(lock)

folder, command = sys.argv[1], sys.argv[2]
print("ready", flush=True)
sys.stdin.readline()
try:
    held = lock.RunFolderLock(folder, command=command).acquire()
except lock.FolderLockedError as exc:
    print(f"neurofuzzy {command}: error: {exc}", file=sys.stderr)
    sys.exit(2)
print("locked", flush=True)
sys.stdin.read()  # until the test closes stdin (or kills this process)
held.release()
