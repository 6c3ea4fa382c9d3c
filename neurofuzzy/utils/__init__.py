"""Small helpers shared by every stage: progress bars, atomic file writes with content hashes, TOML, run-folder
locks, output-path and memory checks."""

from neurofuzzy.utils.files import atomic_torch_save, atomic_write_bytes, current_umask, read_toml, save_png, write_toml
from neurofuzzy.utils.integrity import (IntegrityError, UnverifiedFileWarning, content_hash, file_digest,
                                        load_torch_file, verify_content_hash)
from neurofuzzy.utils.lock import FolderLockedError, RunFolderLock, remove_stale_temps
from neurofuzzy.utils.paths import OutputPathError, check_output_file, check_output_folder
from neurofuzzy.utils.progress import Progress
from neurofuzzy.utils.resources import (ResourceError, SimulationSize, available_memory_bytes, check_simulation_memory,
                                        estimate_simulation_bytes)

__all__ = ["Progress", "atomic_write_bytes", "atomic_torch_save", "read_toml", "write_toml", "save_png",
           "load_torch_file", "file_digest", "IntegrityError", "RunFolderLock"]
