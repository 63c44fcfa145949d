#!/usr/bin/env python3
"""The crate graph is the architecture: checks it from `cargo metadata`.

1. A crate inside a service's folder (`services/<name>/...`) is a dependency of no crate
   outside that folder: what services share lives in `libraries/`.
2. No crate under `services/` depends on a crate under `tools/`.
3. A crate under `libraries/` or `protocol/` depends only on crates under `libraries/` or
   `protocol/`.
4. `kalmap-test-support` is only ever a dev-dependency.

Every kind of dependency counts (normal, dev, build). Prints the graph, exits 1 on a breach.
"""

import json
import subprocess
import sys
from pathlib import Path, PurePosixPath

meta = json.loads(
    subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps", "--offline"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
)
root = Path(meta["workspace_root"])
folder = {
    p["name"]: PurePosixPath(Path(p["manifest_path"]).parent.relative_to(root).as_posix())
    for p in meta["packages"]
}


def top(path):
    return path.parts[0] if path.parts else "."


def service_dir(path):
    """`services/<name>` of a crate in a service's folder, else None."""
    return PurePosixPath(*path.parts[:2]) if top(path) == "services" else None


breaches = []
for p in sorted(meta["packages"], key=lambda p: str(folder[p["name"]])):
    name, here = p["name"], folder[p["name"]]
    deps = sorted({d["name"] for d in p["dependencies"] if d["name"] in folder})
    for d in p["dependencies"]:
        if d["name"] == "kalmap-test-support" and d["kind"] != "dev":
            breaches.append(f"{name} ({here}) links kalmap-test-support outside its tests")
    print(f"{name:18} {str(here):22} -> {', '.join(deps) or '-'}")
    for dep in deps:
        there = folder[dep]
        home = service_dir(there)
        if home is not None and not (here == home or home in here.parents):
            breaches.append(f"{name} ({here}) depends on {dep}, inside {home}")
        if top(here) == "services" and top(there) == "tools":
            breaches.append(f"service crate {name} ({here}) depends on tool crate {dep}")
        if top(here) in ("libraries", "protocol") and top(there) not in ("libraries", "protocol"):
            breaches.append(f"library {name} ({here}) depends on {dep} ({there})")

for b in breaches:
    print(f"crate graph: {b}", file=sys.stderr)
sys.exit(1 if breaches else 0)
