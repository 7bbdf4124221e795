"""The one lock around gmsh, which keeps global state (meshing and reading ``.geo`` files)."""
from __future__ import annotations

import threading

GMSH_LOCK = threading.Lock()
